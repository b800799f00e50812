# class: expression; expect: unknown function 'sinh'
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: expression, min: 0, expr: 'sinh(q[0])'}
