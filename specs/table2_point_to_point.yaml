# Lutscher & Cheng, Table 2: point-to-point motion with a contact-force inequality.
# The tool moves towards a target behind a wall (the box face at x = 0.7 m); the force
# task (priority 1) keeps the contact force fx within [5, 10] N while the orientation,
# position and posture tasks follow at lower priorities. Joint torques limited to 15 Nm.
taskdsl: 1
name: table2_point_to_point
robot: lwr4
controller:
  rate: 500 Hz
  stiffness: 200 Nm/rad
  regularization: 0.01
  strategy: cascade
limits:
  position: [-120 deg, 120 deg]
  velocity: 20 deg/s
  acceleration: 1000 deg/s^2
  torque: 15 Nm
tasks:
  - name: contact_force
    priority: 1
    type: wrench
    frame: tool
    subspace: [fx]
    min: 5 N
    max: 10 N
    gain: 100
  - {name: keep_orientation, priority: 2, type: orientation, frame: tool, target: initial, gain: 3}
  - {name: reach, priority: 3, type: position, frame: tool, target: [0.8, 0.0, 0.3], gain: 3}
  - {name: posture, priority: 4, type: joint_position, target: 0, gain: 0.3}
scene:
  # Tool at (0.36, 0.50, 0.75) m pointing along +x: 0.27 m in front of the wall and
  # 0.50 m / 0.45 m off the target in y / z. The shoulder joints then move fast enough for
  # their static torque K (q_v - q) to exceed 5 Nm, so the _5nm variant is visibly slower.
  initial: [44 deg, -31 deg, 34 deg, 49 deg, 78 deg, 71 deg, -105 deg]
  duration: 12 s
  timestep: 1 ms
  tool: {frame: tool, type: sphere, size: 0.02}
  obstacles:
    # A wall whose face at x = 0.65 m lies between the start and the reach target
    # (x = 0.8 m is inside it). Frictionless, so that the tool slides along the face while
    # y and z converge and the measured force is the normal force the task bounds.
    - {name: wall, type: box, position: [0.8, 0.0, 0.4], size: [0.15, 0.5, 0.4], friction: 0}
  disturbances: []
