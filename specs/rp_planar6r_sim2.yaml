# Flacco & De Luca (IROS 2015), Sec. V, simulation 2: the planar 6R arm of simulation 1 is
# asked to reach X_B = [4, 3] m and then X_C = [2, -3] m. Neither point is reachable with the
# Y-coordinate of the fifth joint within +-0.5 m: the hard upper bound (above the motion
# task) is never exceeded, so X_B is not reached; the soft lower bound (below the motion
# task) yields, so X_C is reached.
# The spec's target is X_B; the rollout of tests/levels/test_reverse_priority.py moves it
# along the paper's rest-to-rest paths (eq. 25, T_AB = 2 s) X_A -> X_B -> X_C through the
# runtime parameters reach.min/max.
taskdsl: 1
name: rp_planar6r_sim2
robot: {urdf: robots/planar6r.urdf}
controller:
  rate: 1000 Hz                      # T = 1 ms
  strategy: reverse_priority
  # The paper's values: beta_P = beta_V = 0.1, epsilon = 0.1, mu^2 = 0.1, lambda = 0.9.
  reverse_priority: {lambda: 0.9, damping: 0.316, threshold: 0.1, activation_buffer: 0.1, deactivation_buffer: 0.1, blend: false}
limits:
  position: [-180 deg, 180 deg]
  velocity: 50 rad/s
  acceleration: 10000 rad/s^2
  torque: 200 Nm
tasks:
  - {name: y5_upper, priority: 1, type: position, frame: link5, subspace: [y], max: 0.5, gain: 1}
  - {name: reach, priority: 2, type: position, frame: tool, subspace: [x, y], target: [4, 3], gain: 2}
  - {name: y5_lower, priority: 3, type: position, frame: link5, subspace: [y], min: -0.5, gain: 1}
scene:
  initial: [0, 0, 0, 0, 10 deg, -30 deg]
  duration: 4 s
  timestep: 1 ms
