name: t_shape
description: T-shape of the numerical study lying sideways, bar on the left, stem on the right
gravity_mps2: 9.81
object:
  # bar x in [-0.05, -0.02], z in [-0.05, 0.05]; stem x in [-0.02, 0.05], z in [-0.015, 0.015]
  vertices: [[-0.05, -0.05], [-0.02, -0.05], [-0.02, -0.015], [0.05, -0.015], [0.05, 0.015],
             [-0.02, 0.015], [-0.02, 0.05], [-0.05, 0.05]]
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
  start: [0.02, 0.0, 0.0]         # in the stem
  goal: [-0.035, -0.02, 0.1]      # in the bar: the path crosses the junction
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
  # 1/m. The paper's 200 switches over about +/-2 cm, wider than the 1 cm pieces of
  # the pad region (the object inset by r = 1 cm), so the blend would erase the bar.
  # The conservative blend gives up a band of 6/alpha (1 mm here) on the wide side of a
  # junction; a start or goal in it cannot be planned with the smooth containment.
  sigmoid_alpha: 6000.0
