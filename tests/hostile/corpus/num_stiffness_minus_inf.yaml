# class: numbers; expect: stiffness
taskdsl: 1
name: hostile
controller: {stiffness: -.inf}
tasks:
  - {name: a, type: joint_position, target: 0}
