# class: wrong_type; expect: must be a mapping of keys
taskdsl: 1
name: hostile
tasks:
  - just a string
