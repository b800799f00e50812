# class: numbers; expect: NaN and infinity are not allowed
taskdsl: 1
name: hostile
tasks:
  - {name: a, type: position, frame: tool, subspace: [[.nan, 0, 0]], target: 0}
