# class: nesting; expect: must be a list of numbers
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: joint_position, target: [[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[0]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]]}
