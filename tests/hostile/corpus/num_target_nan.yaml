# class: numbers; expect: NaN and infinity are not allowed
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: joint_position, target: .nan}
