# class: names; expect: spec name must be an identifier
taskdsl: 1
name: 'rm -rf /'
tasks:
  - {name: a, type: joint_position, target: 0}
