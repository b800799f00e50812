# class: robot; expect: is a character device
taskdsl: 1
name: hostile
robot: {urdf: /dev/zero}
tasks:
  - {name: a, type: joint_position, target: 0}
