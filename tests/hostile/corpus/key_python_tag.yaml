# class: unknown_key; expect: spec name must be a string
taskdsl: 1
name: !!python/object/apply:os.system ['touch /tmp/taskdsl_pwned']
tasks:
  - {name: a, type: joint_position, target: 0}
