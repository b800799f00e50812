# class: names; expect: must be a mapping of keys
taskdsl: 1
name: hostile
tasks: &cycle
  - *cycle
