# class: wrong_type; expect: 'target' of orientation task 'a'
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: orientation, frame: tool, target: 0}
