# class: wrong_type; expect: keys of task 'a' must be names
taskdsl: 1
name: hostile
tasks:
  - {1: a, name: a, type: joint_position, target: 0}
