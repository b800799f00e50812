# class: expression; expect: of a 3x1 and a 3x3 value
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: expression, min: 0, expr: 'position(tool) + rotation(tool)'}
