# class: unknown_key; expect: unknown key 'stifness'
taskdsl: 1
name: hostile
controller: {stifness: 200}
tasks:
  - {name: a, type: joint_position, target: 0}
