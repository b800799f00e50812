# class: unknown_key; expect: unknown key 'traget'
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: joint_position, traget: 0}
