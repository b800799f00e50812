# class: numbers; expect: must be a positive integer
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: joint_position, target: 0, priority: .inf}
