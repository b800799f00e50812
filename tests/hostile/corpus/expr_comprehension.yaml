# class: expression; expect: expected
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: expression, min: 0, expr: '[x for x in q]'}
