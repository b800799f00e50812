# class: yaml; expect: YAML syntax error
taskdsl: 1
	name: hostile
