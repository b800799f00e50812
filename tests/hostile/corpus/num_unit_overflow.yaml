# class: numbers; expect: finite
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: joint_position, max: '1e400 deg'}
