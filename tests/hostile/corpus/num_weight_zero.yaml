# class: numbers; expect: weight of task 'a' must be a positive number
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: joint_position, target: 0, weight: 0}
