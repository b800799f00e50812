# class: numbers; expect: finite
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: joint_position, target: 1.0e+400}
