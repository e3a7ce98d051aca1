name: sim_l_shape
description: Table II L (60 x 60 mm, 10 mm thick, 12 g), arm on the left, foot along the bottom, for the Panda simulation
gravity_mps2: 9.81
object:
  # arm x in [-0.03, -0.015], z in [-0.03, 0.03]; foot x in [-0.015, 0.03], z in [-0.03, -0.015]
  vertices: [[-0.03, -0.03], [0.03, -0.03], [0.03, -0.015], [-0.015, -0.015], [-0.015, 0.03], [-0.03, 0.03]]
  mass_kg: 0.012
  thickness_m: 0.01
grasp:                          # Panda fingers: 20 N per finger on mu_s = 1.0 pads
  friction_budget_N: 40.0
  finger_friction: 1.0
  pad_radius_m: 0.005
  pressure_constant: 0.6
pushers:
  - {name: floor, normal: [0, 1], friction: 0.8}
  - {name: ceiling, normal: [0, -1], friction: 0.8}
  - {name: left_wall, normal: [1, 0], friction: 0.8}
  - {name: right_wall, normal: [-1, 0], friction: 0.8}
problem:
  start: [0.015, -0.0225, 0.0]
  goal: [-0.0225, 0.015, 0.1]
  num_steps: 3
  horizon_s: 2.0
  epsilon: 5.0e-4
  theta_limit_rad: 0.5
weights:                        # the paper's weights (Sec. VI)
  lambda_s: 0.9
  lambda_theta: 0.1
  lambda_p: 0.1
  lambda_e: 0.1
  lambda_kl: 0.1
  sigmoid_alpha: 4000.0
