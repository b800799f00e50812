# class: names; expect: unknown key 'tool' in scene tool
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: joint_position, target: 0}
scene: &s
  tool: *s
