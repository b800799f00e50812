# class: wrong_type; expect: unsupported format version
taskdsl: 'one'
name: hostile
tasks:
  - {name: a, type: joint_position, target: 0}
