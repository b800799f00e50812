# class: wrong_type; expect: 'target' of task 'a'
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: joint_position, target: true}
