# class: robot; expect: is a directory
taskdsl: 1
name: hostile
robot: {urdf: .}
tasks:
  - {name: a, type: joint_position, target: 0}
