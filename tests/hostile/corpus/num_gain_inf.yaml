# class: numbers; expect: gain of task 'a'
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: joint_position, target: 0, gain: .inf}
