# Lutscher & Cheng, Fig. 5 (rho = 0, decoupled): as fig5_rho0.yaml, but the position
# task only controls y and z, so it no longer competes with the force task along x.
taskdsl: 1
name: fig5_rho0_decoupled
robot: lwr4
controller:
  rate: 500 Hz
  stiffness: 200 Nm/rad
  regularization: 0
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
  - {name: reach, priority: 3, type: position, frame: tool, subspace: [y, z], target: [0.8, 0.0, 0.3], gain: 3}
  - {name: posture, priority: 4, type: joint_position, target: 0, gain: 0.3}
scene:
  # Tool pointing along +x, 0.13 m in front of the wall, off the target in y and z.
  initial: [25 deg, -18 deg, 0, 100 deg, 45 deg, 38 deg, -38 deg]
  duration: 10 s
  timestep: 1 ms
  tool: {frame: tool, type: sphere, size: 0.02}
  obstacles:
    # A wall whose face at x = 0.65 m lies between the start and the reach target
    # (x = 0.8 m is inside it). Low friction, so that the tool can slide along the face
    # while y and z converge.
    - {name: wall, type: box, position: [0.8, 0.0, 0.4], size: [0.15, 0.5, 0.4], friction: 0.1}
  disturbances: []
