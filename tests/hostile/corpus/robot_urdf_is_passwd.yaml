# class: robot; expect: is not valid XML
taskdsl: 1
name: hostile
robot: {urdf: /etc/passwd}
tasks:
  - {name: a, type: joint_position, target: 0}
