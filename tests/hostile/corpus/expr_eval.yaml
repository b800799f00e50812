# class: expression; expect: unknown function 'eval'
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: expression, min: 0, expr: 'eval(1)'}
