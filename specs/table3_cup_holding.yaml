# Lutscher & Cheng, Table 3: holding a cup. The orientation is kept (priority 1), the
# tool stays inside a box [0.2, 0.5] x [0.2, 0.5] x [0.4, 0.7] m (a position range,
# priority 2), and otherwise the joints are compliant (zero joint torque, priority 3).
# A disturbance pushes the tool out of the box for a while; the range task pulls it back.
taskdsl: 1
name: table3_cup_holding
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
  - {name: keep_orientation, priority: 1, type: orientation, frame: tool, target: initial, gain: 3}
  - name: stay_in_box
    priority: 2
    type: position
    frame: tool
    min: [0.2, 0.2, 0.4]
    max: [0.5, 0.5, 0.7]
    gain: 3
  - {name: compliance, priority: 3, type: joint_torque, target: 0 Nm, gain: 100}
scene:
  # The cup (tool pointing down) at (0.42, 0.42, 0.55) m, inside the box, 0.08 m from its
  # +x and +y faces.
  initial: [45 deg, -31 deg, 0, 63 deg, 0, -86 deg, 0]
  duration: 8 s
  timestep: 1 ms
  tool: {frame: tool, type: sphere, size: 0.02}
  obstacles: []
  disturbances:
    # A person pushes the hand outwards (+x, +y, about 21 N) from 1 s to 5.5 s: the
    # compliant arm yields (the torque task lets q_v follow q) until the virtual tool
    # reaches the box faces x = y = 0.5 m (and z = 0.4 m, as the push also lowers the hand);
    # there the arm only deflects by the impedance, and springs back when released.
    - {body: link7, force: [15 N, 15 N, 0], torque: [0, 0, 0], start: 1 s, end: 5.5 s}
