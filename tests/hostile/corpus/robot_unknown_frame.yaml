# class: robot; expect: unknown frame 'tool0'
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: position, frame: tool0, target: 0}
