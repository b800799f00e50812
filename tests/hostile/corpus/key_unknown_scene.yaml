# class: unknown_key; expect: unknown key 'gravity'
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: joint_position, target: 0}
scene: {gravity: 0}
