# class: wrong_type; expect: robot
taskdsl: 1
name: hostile
robot: 5
tasks:
  - {name: a, type: joint_position, target: 0}
