# class: wrong_type; expect: stiffness
taskdsl: 1
name: hostile
controller: {stiffness: {joint1: 200}}
tasks:
  - {name: a, type: joint_position, target: 0}
