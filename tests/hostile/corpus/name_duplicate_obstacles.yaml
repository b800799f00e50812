# class: names; expect: duplicate obstacle name 'wall'
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: joint_position, target: 0}
scene:
  obstacles:
    - {name: wall, type: plane}
    - {name: wall, type: plane}
