name: square
description: 0.1 m square plate of the paper's numerical study (one parameter set for all planners)
gravity_mps2: 9.81
object:
  vertices: [[-0.05, -0.05], [0.05, -0.05], [0.05, 0.05], [-0.05, 0.05]]   # m, CCW
  mass_kg: 0.5
  thickness_m: 0.02
grasp:
  friction_budget_N: 40.0         # mu_s * F_N = 0.8 * 50 N (reference optimizer)
  finger_friction: 0.8            # mu_s
  pad_radius_m: 0.01              # r
  pressure_constant: 0.6          # e
pushers:                        # fixed faces; normal points into the object (frame O)
  - {name: floor, normal: [0, 1], friction: 0.8}
  - {name: ceiling, normal: [0, -1], friction: 0.8}
  - {name: left_wall, normal: [1, 0], friction: 0.8}
  - {name: right_wall, normal: [-1, 0], friction: 0.8}
problem:
  start: [0.02, 0.01, 0.0]        # (x m, z m, theta rad): pad centre in the object frame
  goal: [-0.025, -0.02, 0.1]
  num_steps: 3
  horizon_s: 2.0
  epsilon: 1.0e-4
  theta_limit_rad: 0.5
weights:                        # the paper's weights (Sec. VI)
  lambda_s: 0.9
  lambda_theta: 0.1
  lambda_p: 0.1
  lambda_e: 0.1
  lambda_kl: 0.1
  sigmoid_alpha: 200.0            # 1/m (unused: the square is convex)
