# class: wrong_type; expect: spec name must be a string
taskdsl: 1
name: [a, b]
tasks:
  - {name: a, type: joint_position, target: 0}
