# class: encoding; expect: not UTF-8
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: joint_position, target: 0}
# í €
