# class: wrong_type; expect: must be a positive integer, got a list
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: joint_position, target: 0, priority: [1]}
