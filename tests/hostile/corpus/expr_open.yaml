# class: expression; expect: unknown function 'open'
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: expression, min: 0, expr: 'open(etc)'}
