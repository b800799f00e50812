# class: names; expect: duplicate task name 'a'
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: joint_position, target: 0}
  - {name: a, type: joint_torque, target: 0}
