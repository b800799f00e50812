# class: yaml; expect: expected a single document
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: joint_position, target: 0}
---
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: joint_position, target: 0}
