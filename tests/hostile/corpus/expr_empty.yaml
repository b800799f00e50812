# class: expression; expect: needs 'expr'
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: expression, min: 0, expr: '   '}
