# class: wrong_type; expect: must be a list of tasks
taskdsl: 1
name: hostile
tasks: {name: a, type: joint_position}
