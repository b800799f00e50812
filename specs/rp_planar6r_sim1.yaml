# Flacco & De Luca (IROS 2015), Sec. V, simulation 1: a planar 6R arm (unit links) moves its
# end effector from q0 = (0, 0, 0, 0, 10, -30) deg to X_B = [2, -2] m while the Y-coordinate
# of the fifth joint stays within +-0.5 m: the upper bound is a hard constraint (above the
# motion task), the lower bound a soft one (below it). Here both bounds can be met.
# The paper's rest-to-rest path (eq. 25, T_AB = 2 s) is fed by tests/levels/
# test_reverse_priority.py through the runtime parameter reach.min/max (with reach.gain =
# K_P); on its own the spec regulates to X_B with the gain below.
taskdsl: 1
name: rp_planar6r_sim1
robot: {urdf: robots/planar6r.urdf}
controller:
  rate: 1000 Hz                      # T = 1 ms
  strategy: reverse_priority
  # The paper's values: beta_P = beta_V = 0.1, epsilon = 0.1, mu^2 = 0.1, lambda = 0.9.
  reverse_priority: {lambda: 0.9, damping: 0.316, threshold: 0.1, activation_buffer: 0.1, deactivation_buffer: 0.1, blend: false}
limits:
  # The paper has no joint limits; these stay out of the way (no acceleration limit in effect).
  position: [-180 deg, 180 deg]
  velocity: 50 rad/s
  acceleration: 10000 rad/s^2
  torque: 200 Nm
tasks:
  # Gain of a bound: Lambda in sigma_dot = Lambda (bound - sigma), the velocity an active
  # constraint is held to (0 at the bound, pulling back beyond it).
  - {name: y5_upper, priority: 1, type: position, frame: link5, subspace: [y], max: 0.5, gain: 1}
  - {name: reach, priority: 2, type: position, frame: tool, subspace: [x, y], target: [2, -2], gain: 2}
  - {name: y5_lower, priority: 3, type: position, frame: link5, subspace: [y], min: -0.5, gain: 1}
scene:
  initial: [0, 0, 0, 0, 10 deg, -30 deg]
  duration: 4 s
  timestep: 1 ms
