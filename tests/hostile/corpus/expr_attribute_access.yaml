# class: expression; expect: needs a 3-vector
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: expression, min: 0, expr: 'q.__class__'}
