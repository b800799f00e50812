# class: names; expect: task name must be an identifier
taskdsl: 1
name: hostile
tasks:
  - {name: 'a; b', type: joint_position, target: 0}
