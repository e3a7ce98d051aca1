"""RRT-MC: the sampling-based baseline (Chavan-Dafle et al.), on the shared motion cones.

The algorithm is the reference implementation's (mechanics.md 5.1) with the fixes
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
  balance (mechanics.md 2.6); see NodeCones
  for why not the polyhedral approximation;
* a node must keep the pad on the object along the whole edge, keep |theta|
  within the limit, and keep the grasp holding the object (grasp_margin > 0);
* the goal check uses the paper's d.

Every node's cones come from `drake_prepush.mechanics` and are computed once,
when the node is first extended. States are (x m, z m, theta rad): the pad
centre in the object frame and the relative angle; twists are state rates
(m/s, m/s, rad/s).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from drake_prepush import mechanics, plan
from drake_prepush.errors import InputError
from drake_prepush.files import quote
from drake_prepush.scenario import Scenario

# s. The reference integrates every edge over dt = 1 (mechanics.md 4.1). Cones are
# scale invariant, so dt only sets the plan's speeds (about step m/s), not its geometry.
EDGE_DURATION_S = 1.0
# Random draws are made in blocks (one Generator call per block, not per iteration);
# the block size is part of what makes a seed reproduce a tree, so it is fixed here.
SAMPLE_BLOCK = 512
# Relative residual below which a twist is in a pusher's exact cone: the stricter of the
# two tolerances check_plan applies, so every edge the tree keeps passes the check.
MEMBERSHIP_REL_TOL = min(plan.CONE_REL_TOL, plan.EXACT_REL_TOL)


@dataclass
class RrtTree:
    """The grown tree, as arrays indexed by node (node 0 is the start).

    states (n, 3): (x m, z m, theta rad). parents (n,): parent node, -1 for the root.
    pushers (n,): index into scenario.pushers of the edge into the node, -1 for the root.
    twists (n, 3): executed state rate of that edge (m/s, m/s, rad/s); durations are EDGE_DURATION_S.
    sampled_twists (n, 3): the twist toward the sample, before any projection (kept for audits).
    projected (n,): whether the sampled twist was projected onto the cone (else it was inside).
    goal_distances (n,): d(node, goal) with the scenario's weights.
    history: [(elapsed_s, best goal distance, nodes, iterations)], one row at the start and one
    per improvement, so the best distance after any budget can be read off.
    """

    states: np.ndarray
    parents: np.ndarray
    pushers: np.ndarray
    twists: np.ndarray
    sampled_twists: np.ndarray
    projected: np.ndarray
    goal_distances: np.ndarray
    history: list
    iterations: int
    elapsed_s: float
    reached: bool
    stop_reason: str
    counters: dict = field(default_factory=dict)

    @property
    def node_count(self) -> int:
        return len(self.states)

    @property
    def best_index(self) -> int:
        """The node nearest the goal (the first such node on ties)."""
        return int(np.argmin(self.goal_distances))

    def path_to(self, index: int) -> list[int]:
        """Node indices from the root to `index`."""
        path = [int(index)]
        while self.parents[path[-1]] >= 0:
            path.append(int(self.parents[path[-1]]))
        return path[::-1]

    def best_distance_at(self, elapsed_s: float) -> float:
        """The best goal distance the tree had reached after `elapsed_s` seconds of planning."""
        best = self.history[0][1]
        for row_elapsed, distance, _, _ in self.history:
            if row_elapsed > elapsed_s:
                break
            best = distance
        return best


class _NearestNeighbours:
    """Exact nearest neighbour over a growing point set.

    A cKDTree holds the points up to the last rebuild; newer points are searched
    by brute force until the tail grows to a quarter of the tree (at least 64,
    at most 1024 points), then the tree is rebuilt. This keeps queries and
    amortised rebuilds cheap as the tree grows. Results are exact either way,
    so the rebuild schedule does not change which node is found.
    """

    def __init__(self, capacity: int = 1024):
        self._points = np.empty((capacity, 3))
        self._count = 0
        self._tree = None
        self._built = 0

    def add(self, point) -> None:
        if self._count == len(self._points):
            self._points = np.concatenate([self._points, np.empty_like(self._points)])
        self._points[self._count] = point
        self._count += 1
        tail = self._count - self._built
        if tail > max(64, min(1024, self._built // 4)):
            self._tree = cKDTree(self._points[:self._count])
            self._built = self._count

    def nearest(self, point) -> int:
        best_index, best_distance = -1, math.inf
        if self._tree is not None:
            best_distance, best_index = self._tree.query(point)
        if self._count > self._built:
            tail = self._points[self._built:self._count] - point
            distances = np.sqrt(np.einsum("ij,ij->i", tail, tail))
            k = int(np.argmin(distances))
            # Strictly closer only: ties keep the older (lower-index) node.
            if distances[k] < best_distance:
                best_index = self._built + k
        return int(best_index)


def segment_in_region(region, start_xz, end_xz) -> bool:
    """Whether the whole straight segment start -> end lies in the (possibly non-convex) pad
    region (the exact test, geometry.Region.segment_inside): checking the end points alone
    would let an edge of the T or L cut a corner."""
    return region.segment_inside(start_xz, end_xz)


# Edge pairs (i, j) of a pusher's wrench cone W_p = cone{4 edge wrenches}. Its faces are
# spanned by pairs of edges, so every face lies on one of these six segments.
EDGE_PAIRS = tuple((i, j) for i in range(4) for j in range(i + 1, 4))
# Points per segment of the projection's grid search. Each refinement shrinks the
# bracket by (GRID_POINTS - 1) / 2 = 32: the coarse grid and two refinements resolve
# the edge-pair parameter t to 1 / 65536.
GRID_POINTS = 65
REFINE_LEVELS = 2


def _segment_weights(pair: int, t) -> np.ndarray:
    """(K, 4) edge weights (1 - t) e_i + t e_j on the segment of EDGE_PAIRS[pair]."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    weights = np.zeros((len(t), 4))
    i, j = EDGE_PAIRS[pair]
    weights[:, i], weights[:, j] = 1.0 - t, t
    return weights


_GRID = np.linspace(0.0, 1.0, GRID_POINTS)
_COARSE_WEIGHTS = np.concatenate([_segment_weights(pair, _GRID) for pair in range(len(EDGE_PAIRS))])


class NodeCones:
    """The exact motion cones of every pusher at one node's pad position (mechanics.md 2.6).

    The polyhedral cone{edge twists} is no use here: under gravity the floor's four
    edges positively span all of R^3 on the square, so it would admit every twist.
    Membership is the exact force-balance check `mechanics.exact_membership`, at the
    tolerance `check_plan` applies.

    Projection. Each direction of the wrench cone W_p gives one ray of the exact
    motion cone (`mechanics.exact_cone_twists`), and the map is a homeomorphism of
    direction sets (a radial map onto the limit surface from the gravity load, then
    its normal), so the boundary of the motion cone is the image of W_p's faces.
    The closest point of a ray c r (c >= 0, |r| = 1) to x is max(0, r.x) r, and
    r.x has no local maximum on the sphere other than at x itself, so for an x
    outside the cone the best ray lies on the boundary: a 1-D search over the six
    edge pairs (a grid, then REFINE_LEVELS finer grids around the best point). The
    result is exactly a stable push; in a spot check its distance was within 0.15 %
    of the twist's norm of `mechanics.project_exact`'s, at 1/50 of the time. The
    coarse grid's rays are computed once per node and pusher, when first needed.
    """

    def __init__(self, scenario: Scenario, pad_xz):
        self.scenario = scenario
        self.pad_xz = np.asarray(pad_xz, dtype=float)[:2]
        self.scale = mechanics.scaling(scenario)
        self.feasible = bool(mechanics.grasp_margin(scenario, self.pad_xz) > 0)
        self._rays: dict[int, np.ndarray] = {}

    @property
    def pusher_count(self) -> int:
        return len(self.scenario.pushers)

    def contains(self, pusher: int, twist) -> bool:
        if not self.feasible:
            return False
        return mechanics.exact_membership(self.scenario, pusher, self.pad_xz, twist,
                                          rel_tol=MEMBERSHIP_REL_TOL, strict=False).inside

    def _unit_rays(self, pusher: int, weights) -> np.ndarray:
        return mechanics.exact_cone_twists(self.scenario, pusher, self.pad_xz, weights) * self.scale

    def project(self, pusher: int, twist) -> tuple[np.ndarray, float]:
        """(projection as a state rate, distance in scaled coordinates): the twist itself when
        the cone contains it, a zero projection when every ray points away from it."""
        twist = np.asarray(twist, dtype=float)
        if self.contains(pusher, twist):
            return twist, 0.0
        return self.project_outside(pusher, twist)

    def project_outside(self, pusher: int, twist) -> tuple[np.ndarray, float]:
        """`project` for a twist known to be outside the cone (the boundary search only)."""
        target = np.asarray(twist, dtype=float) * self.scale
        if not self.feasible:
            return np.zeros(3), float(np.linalg.norm(target))
        rays = self._rays.get(pusher)
        if rays is None:
            rays = self._rays[pusher] = self._unit_rays(pusher, _COARSE_WEIGHTS)
        alignment = rays @ target
        best = int(np.argmax(alignment))
        best_alignment, best_ray = float(alignment[best]), rays[best]
        pair, t = best // GRID_POINTS, _GRID[best % GRID_POINTS]
        half_width = 1.0 / (GRID_POINTS - 1)
        for _ in range(REFINE_LEVELS):
            ts = np.linspace(max(0.0, t - half_width), min(1.0, t + half_width), GRID_POINTS)
            fine = self._unit_rays(pusher, _segment_weights(pair, ts))
            fine_alignment = fine @ target
            k = int(np.argmax(fine_alignment))
            if fine_alignment[k] > best_alignment:
                best_alignment, best_ray, t = float(fine_alignment[k]), fine[k], ts[k]
            half_width *= 2.0 / (GRID_POINTS - 1)
        projection = max(0.0, best_alignment) * best_ray
        return projection / self.scale, float(np.linalg.norm(projection - target))


def choose_pusher(cones: NodeCones, twist) -> tuple[int, np.ndarray, bool, float]:
    """The pusher that executes `twist`: (pusher index, executed twist, projected?, distance).

    If some pusher's exact cone contains the twist, the first such pusher executes
    it unchanged (distance 0). Otherwise every pusher's cone projects it (scaled
    coordinates, omega times r e) and the closest projection is executed, the
    lowest index on ties. Either way the index returned is the cone that contains
    what is executed: the fix of E10, where the reference recorded pusher 0 for
    every contained twist. Returns index -1 when no cone is feasible.
    """
    twist = np.asarray(twist, dtype=float)
    if not cones.feasible:
        return -1, np.zeros(3), True, math.inf
    for index in range(cones.pusher_count):
        if cones.contains(index, twist):
            return index, twist, False, 0.0
    best_index, best_projection, best_distance = -1, np.zeros(3), math.inf
    for index in range(cones.pusher_count):
        projection, distance = cones.project_outside(index, twist)
        if distance < best_distance:
            best_index, best_projection, best_distance = index, projection, distance
    return best_index, best_projection, True, best_distance


def validate_parameters(budget_s, step, goal_bias, seed, max_nodes) -> None:
    """Raises InputError naming the option, the value and what was expected."""
    def number(value):
        return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)

    if not number(budget_s) or not math.isfinite(budget_s) or budget_s <= 0:
        raise InputError(f"--budget {quote(budget_s)}: expected a positive, finite number of seconds")
    if not number(step) or not math.isfinite(step) or step <= 0:
        raise InputError(f"--step {quote(step)}: expected a positive, finite step length in m")
    if not number(goal_bias) or not math.isfinite(goal_bias) or not 0.0 <= goal_bias <= 1.0:
        raise InputError(f"--goal-bias {quote(goal_bias)}: expected a probability in [0, 1]")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"--seed {quote(seed)}: expected a non-negative integer")
    if max_nodes is not None and (isinstance(max_nodes, bool) or not isinstance(max_nodes, (int, np.integer))
                                  or max_nodes < 1):
        raise InputError(f"--max-nodes {quote(max_nodes)}: expected a positive integer (or no node limit)")


def grow_tree(scenario: Scenario, start, goal, *, budget_s: float, step: float, goal_bias: float,
              seed: int, max_nodes: int | None = None) -> RrtTree:
    """Grows the RRT-MC tree from `start` toward `goal` until a budget runs out or d <= epsilon.

    Budgets: `budget_s` of wall time (s) and, optionally, `max_nodes` nodes
    including the root. Wall time varies between runs; for the same seed the
    sequence of samples and of accepted nodes does not, so a run that stops on
    `max_nodes` always returns the same tree, and a run that stops on time
    returns a prefix of it. Start and goal are those of a checked problem (`planners.problem`);
    only RRT-MC's own parameters are checked here.
    (Over 80 lines: one loop whose steps are mechanics.md 5.1's, in the order of the random draws.)
    """
    validate_parameters(budget_s, step, goal_bias, seed, max_nodes)
    weights = scenario.weights
    if weights.lambda_s <= 0:
        raise InputError(f"{scenario.source}: weights.lambda_s = {weights.lambda_s}: RRT-MC needs "
                         "lambda_s > 0 (its metric is in metres of pad travel)")
    start = np.asarray(start, dtype=float)
    goal = np.asarray(goal, dtype=float)
    limit = scenario.problem.theta_limit_rad
    region = scenario.pad_region

    clock_start = time.perf_counter()
    # The nearest-neighbour metric uses the goal metric's weights, divided by lambda_s
    # so that `step` is in metres of pad travel (a pure rotation of s / (lt/ls) rad).
    metric = np.array([1.0, 1.0, weights.lambda_theta / weights.lambda_s])
    epsilon = scenario.problem.epsilon
    rng = np.random.default_rng(int(seed))
    box_lo = np.array([region.bounds[0], region.bounds[1], -limit])
    box_hi = np.array([region.bounds[2], region.bounds[3], limit])

    states = [start.copy()]
    parents, pushers, twists, sampled, projected = [-1], [-1], [np.zeros(3)], [np.zeros(3)], [False]
    distances = [weights.goal_distance(start, goal)]
    cone_cache: dict[int, NodeCones] = {}
    neighbours = _NearestNeighbours()
    neighbours.add(start * metric)
    history = [(0.0, distances[0], 1, 0)]
    counters = {"samples_goal": 0, "rejected_step_not_closer": 0, "rejected_no_cone": 0,
                "rejected_zero_twist": 0, "rejected_theta_limit": 0, "rejected_left_region": 0,
                "rejected_grasp": 0, "rejected_projection_not_closer": 0, "accepted_inside": 0,
                "accepted_projected": 0}

    best = distances[0]
    reached = best <= epsilon
    iterations = 0
    stop_reason = "reached" if reached else ""
    block_index = SAMPLE_BLOCK
    while not reached:
        if max_nodes is not None and len(states) >= max_nodes:
            stop_reason = "max_nodes"
            break
        elapsed = time.perf_counter() - clock_start
        if elapsed >= budget_s:
            stop_reason = "budget"
            break
        if block_index == SAMPLE_BLOCK:
            goal_draws = rng.random(SAMPLE_BLOCK)
            box_draws = rng.uniform(box_lo, box_hi, size=(SAMPLE_BLOCK, 3))
            block_index = 0
        iterations += 1
        if goal_draws[block_index] < goal_bias:
            sample = goal
            counters["samples_goal"] += 1
        else:
            sample = box_draws[block_index]
        block_index += 1

        near = neighbours.nearest(sample * metric)
        q_near = states[near]
        offset = (sample - q_near) * metric
        length = float(np.linalg.norm(offset))
        if length == 0.0:
            counters["rejected_zero_twist"] += 1
            continue
        # Fixed step toward the sample, in the weighted metric (mechanics.md 5.1 step 3).
        q_step = q_near + (step / length) * offset / metric
        d_near = distances[near]
        if not weights.goal_distance(q_step, goal) < d_near:
            counters["rejected_step_not_closer"] += 1
            continue

        cones = cone_cache.get(near)
        if cones is None:
            cones = cone_cache[near] = NodeCones(scenario, q_near)
        twist = (q_step - q_near) / EDGE_DURATION_S
        pusher, executed, was_projected, _ = choose_pusher(cones, twist)
        if pusher < 0:
            counters["rejected_no_cone"] += 1
            continue
        if not np.any(executed):
            counters["rejected_zero_twist"] += 1
            continue
        # The same forward-Euler step a plan rollout makes, so the plan's states are the nodes.
        q_new = q_near + EDGE_DURATION_S * executed
        if abs(q_new[2]) > limit:
            counters["rejected_theta_limit"] += 1
            continue
        if not (region.contains(q_new[None, :2])[0] and segment_in_region(region, q_near[:2], q_new[:2])):
            counters["rejected_left_region"] += 1
            continue
        # grasp_margin is concave in the pad position, so holding at both ends holds along the edge.
        if not mechanics.grasp_margin(scenario, q_new[:2]) > 0:
            counters["rejected_grasp"] += 1
            continue
        d_new = weights.goal_distance(q_new, goal)
        if not d_new < d_near:
            counters["rejected_projection_not_closer"] += 1
            continue

        states.append(q_new)
        parents.append(near)
        pushers.append(pusher)
        twists.append(np.array(executed, dtype=float))
        sampled.append(twist)
        projected.append(was_projected)
        distances.append(d_new)
        neighbours.add(q_new * metric)
        counters["accepted_projected" if was_projected else "accepted_inside"] += 1
        if d_new < best:
            best = d_new
            history.append((time.perf_counter() - clock_start, best, len(states), iterations))
            if best <= epsilon:
                reached = True
                stop_reason = "reached"

    elapsed = time.perf_counter() - clock_start
    history.append((elapsed, best, len(states), iterations))
    return RrtTree(
        states=np.array(states), parents=np.array(parents, dtype=int), pushers=np.array(pushers, dtype=int),
        twists=np.array(twists), sampled_twists=np.array(sampled), projected=np.array(projected, dtype=bool),
        goal_distances=np.array(distances), history=history, iterations=iterations, elapsed_s=elapsed,
        reached=reached, stop_reason=stop_reason, counters=counters)


def plan_rrt(scenario: Scenario, start, goal, *, budget_s: float, step: float, goal_bias: float,
             seed: int, max_nodes: int | None = None) -> tuple[dict, dict]:
    """RRT-MC plan (method "rrt") from `start` toward `goal`: (plan, {"tree": the grown RrtTree}).

    The plan is the path to the node nearest the goal.

    Grows the tree (see `grow_tree` for the budgets and reproducibility) and turns
    the path from the root to the best node into plan segments, one per edge, each
    with its executed twist (state rate), the pusher whose exact cone holds it at
    the edge's start and the duration EDGE_DURATION_S (longer where the edge would be faster than
    the scenario's speed limit). `make_plan` re-checks every
    segment and sets `reached`. Extras: `nodes`, `iterations`, `stop_reason`,
    `best_distance_history` as [elapsed_s, best goal distance, nodes, iterations]
    rows, and `rrt` with the parameters, which edges were projected, and counters
    of why candidate nodes were rejected.
    """
    tree = grow_tree(scenario, start, goal, budget_s=budget_s, step=step, goal_bias=goal_bias, seed=seed,
                     max_nodes=max_nodes)
    edges = tree.path_to(tree.best_index)[1:]
    extra = {
        "nodes": tree.node_count,
        "iterations": tree.iterations,
        "stop_reason": tree.stop_reason,
        "best_distance_history": [[float(t), float(d), int(n), int(i)] for t, d, n, i in tree.history],
        "rrt": {
            "budget_s": float(budget_s), "step": float(step), "goal_bias": float(goal_bias), "seed": int(seed),
            "max_nodes": None if max_nodes is None else int(max_nodes),
            "edge_duration_s": EDGE_DURATION_S,
            "best_node": tree.best_index,
            "path_nodes": [int(k) for k in edges],
            "projected": [bool(tree.projected[k]) for k in edges],
            "counters": {key: int(value) for key, value in tree.counters.items()},
        },
    }
    twists = tree.twists[edges].reshape(-1, 3)
    # An edge faster than the scenario's speed limit takes longer: the same displacement, within the limit.
    stretch = np.maximum(1.0, plan.peak_speeds(scenario, twists) / scenario.problem.speed_limit_mps)
    result = plan.make_plan(
        scenario, start, goal, method="rrt", solver="rrt-mc", status=tree.stop_reason,
        solve_time_s=tree.elapsed_s, pushers=tree.pushers[edges].tolist(),
        twists=twists / stretch[:, None], durations=EDGE_DURATION_S * stretch, extra=extra)
    return result, {"tree": tree}
