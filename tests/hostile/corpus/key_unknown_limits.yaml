# class: unknown_key; expect: unknown key 'jerk'
taskdsl: 1
name: hostile
limits: {jerk: 5}
tasks:
  - {name: a, type: joint_position, target: 0}
