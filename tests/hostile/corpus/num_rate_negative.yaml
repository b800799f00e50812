# class: numbers; expect: controller rate
taskdsl: 1
name: hostile
controller: {rate: -500 Hz}
tasks:
  - {name: a, type: joint_position, target: 0}
