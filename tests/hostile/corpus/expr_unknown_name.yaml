# class: expression; expect: unknown name 'os'
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: expression, min: 0, expr: 'os'}
