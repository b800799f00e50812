# class: yaml; expect: empty spec
# nothing here
