# class: yaml; expect: YAML syntax error
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: joint_position, target: [0, 1
