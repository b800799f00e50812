# class: wrong_type; expect: 'expr' of task 'a' must be a string
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: expression, min: 0, expr: 5}
