# class: expression; expect: unknown frame 'hand'
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: expression, min: 0, expr: 'position(hand).z'}
