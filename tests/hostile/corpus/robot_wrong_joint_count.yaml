# class: robot; expect: expected 7
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: joint_position, target: [0, 0, 0]}
