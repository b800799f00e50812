# class: names; expect: duplicate key 'target'
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: joint_position, target: 0, target: 1}
