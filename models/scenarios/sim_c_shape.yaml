name: sim_c_shape
description: C-shaped plate for the Panda simulation, c_shape's outline (100 x 100 mm, a 50 x 30 mm notch cut from the right side) with the Table II square's mechanics (20 mm thick, 103 g at its density)
gravity_mps2: 9.81
object:
  vertices: [[-0.05, -0.05], [0.05, -0.05], [0.05, -0.015], [0.0, -0.015], [0.0, 0.015], [0.05, 0.015], [0.05, 0.05], [-0.05, 0.05]]   # m, CCW
  mass_kg: 0.103                # sim_square's 121 g per 0.01 m^2 on 0.0085 m^2
  thickness_m: 0.02
grasp:                          # Panda fingers: 20 N per finger on mu_s = 1.0 pads (as sim_square)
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
  start: [0.025, -0.0325, 0.0]      # in the lower arm
  goal: [-0.025, 0.0, 0.1]         # in the back, beside the notch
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
  sigmoid_alpha: 6000.0           # 1/m, as c_shape (--region sigmoid only)
