name: zigzag
description: S-shaped (zig-zag) plate, 0.12 m, three 0.035 m bars joined alternately at the right and the left
gravity_mps2: 9.81
object:
  vertices: [[-0.06, -0.06], [0.06, -0.06], [0.06, 0.0175], [-0.02, 0.0175], [-0.02, 0.025], [0.06, 0.025], [0.06, 0.06],
              [-0.06, 0.06], [-0.06, -0.0175], [0.02, -0.0175], [0.02, -0.025], [-0.06, -0.025]]   # m, CCW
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
  start: [-0.02, -0.0425, 0.0]      # in the bottom bar
  goal: [0.04, 0.0, 0.1]           # where the right joint meets the middle bar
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
  sigmoid_alpha: 6000.0           # 1/m, see t_shape.yaml (--region sigmoid only)
