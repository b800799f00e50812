# class: numbers; expect: torque limit
taskdsl: 1
name: hostile
limits: {torque: .NaN}
tasks:
  - {name: a, type: joint_position, target: 0}
