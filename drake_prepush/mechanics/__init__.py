"""Motion cones of a line-contact pusher under an ellipsoidal limit surface and gravity.

Conventions (docs/mechanics.md): the plane is (x, z) with z up, angles and
torques counter-clockwise, a x b = a_x b_z - a_z b_x. Wrenches are
(f_x, f_z, tau); twists are *state rates* (x_dot, z_dot, theta_dot): the pad
centre's velocity relative to the object in frame O (m/s) and the relative
angular rate (rad/s). The state P = (x, z, theta) is the pad (frame S) in O.

One implementation serves every planner: the functions taking a pad position
are written with numpy operations only, so `pad_xz` may hold floats,
`AutoDiffXd` or `symbolic.Expression` (numpy object arrays dispatch sqrt).
For a round pad with an isotropic limit surface the cone depends only on the
pad position, never on theta (docs/mechanics.md).

The package, by layer (each imports only the ones above it):

  wrenches    edge and gravity wrenches, the support wrench, the limit surface, the grasp margin
  exact_cone  the exact cone: stable-push membership, the pusher-force fraction, rays and projection,
              the residuals a program imposes
  cones       the closed-form edge solve and `MotionCone` (edge twists, solid angle, membership)

Every public name is re-exported here: use `from drake_prepush import mechanics; mechanics.X`.
"""

from drake_prepush.mechanics.wrenches import (PAIR_MAP, cross2, edge_pair_generators, edge_pair_split,
                                              edge_wrenches, grasp_holding_half_width, grasp_margin,
                                              gravity_load, gravity_wrench, limit_surface_value, pusher_of,
                                              scaling, support_wrench, support_wrench_of)
from drake_prepush.mechanics.exact_cone import (ExactRay, Membership, best_exact_ray, edge_force_fraction,
                                                exact_cone_residuals, exact_cone_twists, exact_membership,
                                                project_exact, simplex_lattice)
from drake_prepush.mechanics.cones import (EdgeSolution, MotionCone, cone_solid_angle, edge_solution,
                                           edge_twists, motion_cone, solve_edges)

__all__ = [
    "PAIR_MAP", "cross2", "edge_pair_generators", "edge_pair_split", "edge_wrenches",
    "grasp_holding_half_width", "grasp_margin", "gravity_load", "gravity_wrench", "limit_surface_value",
    "pusher_of", "scaling", "support_wrench", "support_wrench_of",
    "ExactRay", "Membership", "best_exact_ray", "edge_force_fraction", "exact_cone_residuals",
    "exact_cone_twists", "exact_membership", "project_exact", "simplex_lattice",
    "EdgeSolution", "MotionCone", "cone_solid_angle", "edge_solution", "edge_twists", "motion_cone",
    "solve_edges",
]
