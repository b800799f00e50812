# class: expression; expect: unexpected character ';'
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: expression, min: 0, expr: 'q[0]; q[1]'}
