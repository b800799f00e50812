# Liu, Tan & Padois, "Generalized Hierarchical Control", Sec. V-A / Fig. 2: the hierarchy
# of three tasks on the LWR changes over time, 2 > 1 > 3 => 1 > 2 > 3 => 1 > 3 > 2 => 3 > 1 > 2
# (task 1: end-effector position, 2: elbow position, 3: posture), each change a 1 s
# transition of the priority matrix along eq. (20). The three targets are incompatible
# (the elbow and tool targets are farther apart than the forearm is long, the posture is
# another arm shape), so whichever task is on top converges and the others give way.
# The paper's obstacle plane is left out (no obstacles), as are torque bounds (this
# controller runs at the velocity level, on the virtual set points of a joint impedance).
taskdsl: 1
name: ghc_priority_switch
robot: lwr4
controller:
  rate: 500 Hz
  stiffness: 200 Nm/rad
  regularization: 0.01
  strategy: ghc
  ghc:
    # The tasks' priority numbers give the first hierarchy, 2 > 1 > 3 (elbow on top).
    schedule:
      - {at: 4 s, duration: 1 s, priorities: "reach > elbow > posture"}    # 1 > 2 > 3
      - {at: 9 s, duration: 1 s, priorities: "reach > posture > elbow"}    # 1 > 3 > 2
      - {at: 14 s, duration: 1 s, priorities: "posture > reach > elbow"}   # 3 > 1 > 2
limits:
  velocity: 1 rad/s
  acceleration: 1000 deg/s^2
tasks:
  - {name: reach, priority: 2, type: position, frame: tool, target: [-0.45, 0.35, 0.45], gain: 2}
  - {name: elbow, priority: 1, type: position, frame: link4, target: [-0.05, -0.25, 0.62], gain: 2}
  - {name: posture, priority: 3, type: joint_position, target: [0, 0.3, 0, -1.5, 0, 0.5, 0], gain: 1}
scene:
  initial: [0, 0.5, 0, -1.2, 0, 0.8, 0]   # elbow bent: away from the arm's singularities
  duration: 19 s
  timestep: 1 ms
  tool: {frame: tool, type: sphere, size: 0.02}
  obstacles: []
  disturbances: []
