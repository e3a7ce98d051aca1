"""Growing the RRT-MC tree (docs/mechanics.md) and the plan of its best path.

States are (x m, z m, theta rad): the pad centre in the object frame and the relative angle;
twists are state rates (m/s, m/s, rad/s). See the package docstring for the algorithm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from drake_prepush import mechanics, plan
from drake_prepush.clock import now
from drake_prepush.errors import InputError
from drake_prepush.files import quote
from drake_prepush.rrt.cones import NodeCones, choose_pusher
from drake_prepush.scenario import Scenario

# s. The reference integrates every edge over dt = 1 (docs/mechanics.md). Cones are
# scale invariant, so dt only sets the plan's speeds (about step m/s), not its geometry.
EDGE_DURATION_S = 1.0
# Random draws are made in blocks (one Generator call per block, not per iteration);
# the block size is part of what makes a seed reproduce a tree, so it is fixed here.
SAMPLE_BLOCK = 512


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


# Why a candidate node is not added, in the order the checks run (RrtTree.counters), then how it was.
COUNTERS = ("samples_goal", "rejected_step_not_closer", "rejected_no_cone", "rejected_zero_twist",
            "rejected_theta_limit", "rejected_left_region", "rejected_grasp",
            "rejected_projection_not_closer", "accepted_inside", "accepted_projected")


class _Sampler:
    """Samples in SAMPLE_BLOCK blocks: the goal with probability `goal_bias`, else uniform in the box
    [box_lo, box_hi]. Each block draws the goal coins first, then the box points."""

    def __init__(self, rng: np.random.Generator, goal, goal_bias: float, box_lo, box_hi):
        self._rng, self._goal, self._goal_bias = rng, goal, goal_bias
        self._box_lo, self._box_hi = box_lo, box_hi
        self._index = SAMPLE_BLOCK

    def next(self) -> tuple[np.ndarray, bool]:
        """(sample, whether it is the goal)."""
        if self._index == SAMPLE_BLOCK:
            self._goal_draws = self._rng.random(SAMPLE_BLOCK)
            self._box_draws = self._rng.uniform(self._box_lo, self._box_hi, size=(SAMPLE_BLOCK, 3))
            self._index = 0
        index = self._index
        self._index += 1
        if self._goal_draws[index] < self._goal_bias:
            return self._goal, True
        return self._box_draws[index], False


@dataclass
class _Candidate:
    """An edge that passed every check: from node `near` to `state` by `executed` (pusher `pusher`)."""

    near: int
    state: np.ndarray
    pusher: int
    executed: np.ndarray
    sampled: np.ndarray
    projected: bool
    goal_distance: float


class _Growth:
    """The tree while it grows: node arrays as lists, the nearest-neighbour index, the cones of
    extended nodes and the rejection counters. `extend` runs docs/mechanics.md's steps 2-5 for one
    sample; `add` appends an accepted node."""

    def __init__(self, scenario: Scenario, start, goal, step: float):
        weights = scenario.weights
        self.scenario, self.goal, self.step = scenario, goal, step
        self.limit = scenario.problem.theta_limit_rad
        self.region = scenario.pad_region
        # The nearest-neighbour metric uses the goal metric's weights, divided by lambda_s
        # so that `step` is in metres of pad travel (a pure rotation of s / (lt/ls) rad).
        self.metric = np.array([1.0, 1.0, weights.lambda_theta / weights.lambda_s])
        self.states = [start.copy()]
        self.parents, self.pushers, self.twists = [-1], [-1], [np.zeros(3)]
        self.sampled, self.projected = [np.zeros(3)], [False]
        self.distances = [weights.goal_distance(start, goal)]
        self.cone_cache: dict[int, NodeCones] = {}
        self.neighbours = _NearestNeighbours()
        self.neighbours.add(start * self.metric)
        self.counters = {key: 0 for key in COUNTERS}

    def extend(self, sample) -> _Candidate | None:
        """The candidate node one step from the nearest node toward `sample`, or None (counted)."""
        near = self.neighbours.nearest(sample * self.metric)
        q_near = self.states[near]
        offset = (sample - q_near) * self.metric
        length = float(np.linalg.norm(offset))
        if length == 0.0:
            return self._reject("rejected_zero_twist")
        # Fixed step toward the sample, in the weighted metric (docs/mechanics.md step 3).
        q_step = q_near + (self.step / length) * offset / self.metric
        d_near = self.distances[near]
        if not self.scenario.weights.goal_distance(q_step, self.goal) < d_near:
            return self._reject("rejected_step_not_closer")
        cones = self.cone_cache.get(near)
        if cones is None:
            cones = self.cone_cache[near] = NodeCones(self.scenario, q_near)
        twist = (q_step - q_near) / EDGE_DURATION_S
        pusher, executed, was_projected, _ = choose_pusher(cones, twist)
        if pusher < 0:
            return self._reject("rejected_no_cone")
        if not np.any(executed):
            return self._reject("rejected_zero_twist")
        # The same forward-Euler step a plan rollout makes, so the plan's states are the nodes.
        q_new = q_near + EDGE_DURATION_S * executed
        reason = self._inadmissible(q_near, q_new)
        if reason:
            return self._reject(reason)
        d_new = self.scenario.weights.goal_distance(q_new, self.goal)
        if not d_new < d_near:
            return self._reject("rejected_projection_not_closer")
        return _Candidate(near, q_new, pusher, executed, twist, was_projected, d_new)

    def _inadmissible(self, q_near, q_new) -> str:
        """The counter of the first node condition the edge q_near -> q_new breaks, '' if none."""
        if abs(q_new[2]) > self.limit:
            return "rejected_theta_limit"
        if not (self.region.contains(q_new[None, :2])[0]
                and segment_in_region(self.region, q_near[:2], q_new[:2])):
            return "rejected_left_region"
        # grasp_margin is concave in the pad position, so holding at both ends holds along the edge.
        if not mechanics.grasp_margin(self.scenario, q_new[:2]) > 0:
            return "rejected_grasp"
        return ""

    def _reject(self, counter: str) -> None:
        self.counters[counter] += 1
        return None

    def add(self, node: _Candidate) -> None:
        self.states.append(node.state)
        self.parents.append(node.near)
        self.pushers.append(node.pusher)
        self.twists.append(np.array(node.executed, dtype=float))
        self.sampled.append(node.sampled)
        self.projected.append(node.projected)
        self.distances.append(node.goal_distance)
        self.neighbours.add(node.state * self.metric)
        self.counters["accepted_projected" if node.projected else "accepted_inside"] += 1

    def tree(self, history: list, iterations: int, elapsed_s: float, reached: bool, stop_reason: str) -> RrtTree:
        return RrtTree(
            states=np.array(self.states), parents=np.array(self.parents, dtype=int),
            pushers=np.array(self.pushers, dtype=int), twists=np.array(self.twists),
            sampled_twists=np.array(self.sampled), projected=np.array(self.projected, dtype=bool),
            goal_distances=np.array(self.distances), history=history, iterations=iterations,
            elapsed_s=elapsed_s, reached=reached, stop_reason=stop_reason, counters=self.counters)


def grow_tree(scenario: Scenario, start, goal, *, budget_s: float, step: float, goal_bias: float,
              seed: int, max_nodes: int | None = None) -> RrtTree:
    """Grows the RRT-MC tree from `start` toward `goal` until a budget runs out or d <= epsilon.

    Budgets: `budget_s` of wall time (s) and, optionally, `max_nodes` nodes
    including the root. Wall time varies between runs; for the same seed the
    sequence of samples and of accepted nodes does not, so a run that stops on
    `max_nodes` always returns the same tree, and a run that stops on time
    returns a prefix of it. Start and goal are those of a checked problem (`planners.problem`);
    only RRT-MC's own parameters are checked here.
    """
    validate_parameters(budget_s, step, goal_bias, seed, max_nodes)
    weights = scenario.weights
    if weights.lambda_s <= 0:
        raise InputError(f"{scenario.source}: weights.lambda_s = {weights.lambda_s}: RRT-MC needs "
                         "lambda_s > 0 (its metric is in metres of pad travel)")
    start = np.asarray(start, dtype=float)
    goal = np.asarray(goal, dtype=float)
    clock_start = now()
    limit, bounds = scenario.problem.theta_limit_rad, scenario.pad_region.bounds
    sampler = _Sampler(np.random.default_rng(int(seed)), goal, goal_bias,
                       np.array([bounds[0], bounds[1], -limit]), np.array([bounds[2], bounds[3], limit]))
    growth = _Growth(scenario, start, goal, step)
    epsilon = scenario.problem.epsilon
    best = growth.distances[0]
    history = [(0.0, best, 1, 0)]
    reached = best <= epsilon
    iterations = 0
    stop_reason = "reached" if reached else ""
    while not reached:
        if max_nodes is not None and len(growth.states) >= max_nodes:
            stop_reason = "max_nodes"
            break
        if now() - clock_start >= budget_s:
            stop_reason = "budget"
            break
        iterations += 1
        sample, is_goal = sampler.next()
        growth.counters["samples_goal"] += is_goal
        node = growth.extend(sample)
        if node is None:
            continue
        growth.add(node)
        if node.goal_distance < best:
            best = node.goal_distance
            history.append((now() - clock_start, best, len(growth.states), iterations))
            if best <= epsilon:
                reached, stop_reason = True, "reached"
    elapsed = now() - clock_start
    history.append((elapsed, best, len(growth.states), iterations))
    return growth.tree(history, iterations, elapsed, reached, stop_reason)


def plan_rrt(scenario: Scenario, start, goal, *, budget_s: float = 10.0, step: float = 0.005, goal_bias: float = 0.1,
             seed: int = 0, max_nodes: int | None = None) -> tuple[dict, dict]:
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
    if tree.stop_reason == "budget" and not result["reached"]:
        result["status"] = plan.budget_status(result)   # as every planner says it (stop_reason keeps "budget")
    return result, {"tree": tree}
