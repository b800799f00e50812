# class: expression; expect: unknown function '__import__'
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: expression, min: 0, expr: '__import__(os)'}
