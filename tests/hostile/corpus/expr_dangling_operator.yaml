# class: expression; expect: found the end
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: expression, min: 0, expr: 'q[0] +'}
