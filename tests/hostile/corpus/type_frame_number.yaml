# class: wrong_type; expect: 'frame' of task 'a' must be a string
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: position, frame: 3, target: 0}
