# class: expression; expect: unknown function 'getattr'
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: expression, min: 0, expr: 'getattr(q, x)'}
