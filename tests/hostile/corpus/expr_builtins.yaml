# class: expression; expect: unknown name '__builtins__'
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: expression, min: 0, expr: '__builtins__'}
