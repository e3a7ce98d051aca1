"""RRT-MC: the sampling-based baseline (Chavan-Dafle et al.), on the shared motion cones.

The algorithm is the reference implementation's (docs/mechanics.md) with the fixes
of 5.2, so that it and the NLP are compared on exactly the same mechanics:

* the tree starts at the requested start (the reference ignored it);
* samples are drawn in the pad region's bounding box (x, z) and in
  |theta| <= theta_limit, with probability `goal_bias` the goal itself
  (the reference sampled +/-1 m);
* nearest neighbour by a k-d tree over the weighted state metric
  ||dxz||^2 + (lambda_theta / lambda_s)^2 dtheta^2, the goal metric's weights
  (the reference used an unweighted metric);
* a step of fixed length `step` (m in that metric) toward the sample;
* the greedy transition test: a step is kept only if the paper's goal distance
  d = lambda_s ||dxz|| + lambda_theta |dtheta| strictly decreases;
* the twist (q_s - q_near) / dt is kept if some pusher's motion cone at the
  parent contains it, and otherwise projected onto every feasible pusher's cone
  in scaled coordinates (omega times r e); the closest pusher wins and *its*
  index is recorded (fix of E10). The cones are the *exact* ones of the force
  balance (docs/mechanics.md); see NodeCones
  for why not the polyhedral approximation;
* a node must keep the pad on the object along the whole edge, keep |theta|
  within the limit, and keep the grasp holding the object (grasp_margin > 0);
* the goal check uses the paper's d.

Every node's cones come from `drake_prepush.mechanics` and are computed once,
when the node is first extended. States are (x m, z m, theta rad): the pad
centre in the object frame and the relative angle; twists are state rates
(m/s, m/s, rad/s).

The package: `tree` grows the tree (sampling, nearest neighbour, the checks of a candidate node)
and turns its best path into a plan; `cones` holds the exact cones of one node and the pusher
choice. Every public name is re-exported here (`from drake_prepush import rrt; rrt.plan_rrt`).
"""

from drake_prepush.rrt.cones import (EDGE_PAIRS, GRID_POINTS, MEMBERSHIP_REL_TOL, REFINE_LEVELS, NodeCones,
                                     choose_pusher)
from drake_prepush.rrt.tree import (COUNTERS, EDGE_DURATION_S, SAMPLE_BLOCK, RrtTree, grow_tree, plan_rrt,
                                    segment_in_region, validate_parameters)

__all__ = ["EDGE_PAIRS", "GRID_POINTS", "MEMBERSHIP_REL_TOL", "REFINE_LEVELS", "NodeCones", "choose_pusher",
           "COUNTERS", "EDGE_DURATION_S", "SAMPLE_BLOCK", "RrtTree", "grow_tree", "plan_rrt",
           "segment_in_region", "validate_parameters"]
