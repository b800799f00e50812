# class: wrong_type; expect: subspace of task 'a'
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: position, frame: tool, subspace: 3, target: 0}
