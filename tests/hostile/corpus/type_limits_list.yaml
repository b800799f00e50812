# class: wrong_type; expect: limits must be a mapping
taskdsl: 1
name: hostile
limits: [1, 2]
tasks:
  - {name: a, type: joint_position, target: 0}
