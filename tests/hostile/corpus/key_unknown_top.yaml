# class: unknown_key; expect: unknown key 'task' in the spec
taskdsl: 1
name: hostile
task:
  - {name: a, type: joint_position, target: 0}
