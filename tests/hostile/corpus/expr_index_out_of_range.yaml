# class: expression; expect: out of range
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: expression, min: 0, expr: 'q[99999999999999999999]'}
