# class: wrong_type; expect: controller rate
taskdsl: 1
name: hostile
controller: {rate: 500 m}
tasks:
  - {name: a, type: joint_position, target: 0}
