"""The default pipeline of `plan_nlp`: an anytime best-first search over pusher sequences.

The relaxed solve (`relax.solve_relaxed`) proposes sequences and the search decides which to polish
(`relax.polish_sequence`) next:

* nodes are pusher sequences, kept in a priority queue. The roots of a relaxed solve are its
  roundings (`rounding.root_candidates`: Eq. 10 first, always polished first, then the argmax of
  p * speed, single-pusher sequences and the blend's roundings), each warm-started from the solution
  it rounds; with a warm start (`nlp.warm`: a given plan, or a coarser horizon's) its own sequence
  next, from it. Every root queued is polished before any neighbour or restart (`_Node.tier`): side
  by side, 240 bundled pairs took 2.5 and 10 % less CPU in total (seeds 21 and 11) and 24 held-out
  shape pairs 14-15 % less, all reached either way;
* a node's priority is the heuristic `rounding.sequence_score`, sum_n -log p_n^{m_n} of the blend's p
  (the relaxed p when there is no blend: it has been driven one-hot) plus lambda_kl / lambda_e nats
  per switch (`switch_nats`: a switch's weight in Eq. 14 relative to the entropy's, which is in nats),
  plus log(d / epsilon) (nats too, at least 0) of the goal distance d of its warm start's own rounded
  rollout (`warm_distance`, no solve): a sequence whose starting point already comes close is tried
  first, and a child of a plan that came closer starts closer. That rollout is made when the node
  first comes to the front, queued until then at the heuristic alone (a lower bound: the same order,
  `_Search.pop`), and not at all for a neighbour that could no longer be polished;
* polishing a node evaluates it: its rounded rollout's exact goal distance and checks (and its Eq. 6a
  cost, plan.plan_cost, with switch polishes). A node that misses the goal is expanded: every
  sequence one segment away (`rounding.one_segment_changes`) is queued, warm-started from the
  parent's polished solution, the changed segment from the relaxed solution of the new pusher at its
  own speed (`child_source`); at most `neighbours` children are polished per relaxed solve;
* restarts (relaxed solves from a path through a waypoint, `guess.restart_waypoints`) are nodes too,
  at the priority of the first Eq. 10 rounding plus RESTART_NATS per restart: expanding one solves the
  relaxation again and queues its roots;
* the search stops at the first plan that reaches the goal (the relaxed solve's plain rounding, no
  polish, counts: from a warm start, `nlp.warm`, it often reaches); with `switch_polishes` > 0 it goes on for up
  to that many polishes, in the same order, of the queued sequences and of those next to reached plans
  with fewer switches (warm-started from them), skipping every sequence whose switches alone cost at
  least the best reached plan's Eq. 6a cost (lambda_kl each; the other terms are >= 0: a bound, as in
  branch-and-bound), and keeps the lowest Eq. 6a cost. It also stops when the queue is empty or the
  budget runs out (`Clock`, checked between solves): the best plan so far is returned.

This is the pattern of `drake_prepush.minlp.branch_and_bound` (best-first, warm-started from the parent,
incumbent kept, anytime under a time limit), on fixed sequences instead of relaxed binaries: a polish
is a branch-and-bound leaf (the same program with every pusher fixed) solved on the smaller program of
its sequence; `drake_prepush.clock.Clock` gives both searches the same budget and progress lines.
"""

from __future__ import annotations

import heapq
import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from drake_prepush.nlp.guess import restart_waypoints
from drake_prepush.nlp.relax import finish, polish_sequence, rank, rank_by_cost, solve_relaxed
from drake_prepush.nlp.rounding import (fewer_switch_sequences, one_segment_changes, root_candidates,
                                        rounded_rollout, sequence_score)
from drake_prepush.nlp.solver import SolveError
from drake_prepush.plan import plan_cost, switch_count

RESTART_NATS = 6.0       # priority of restart k: the first Eq. 10 rounding's score + k * this (about a
                         # pusher of p = 0.0025 more, or a warm start 400 epsilon farther from the goal)


def switch_nats(weights) -> float:
    """What a switch adds to the heuristic, in nats: lambda_kl / lambda_e, the weight of a switch in Eq. 14
    (KL term) relative to the entropy's (nats); 1 without entropy (lambda_e = 0), 0 without KL."""
    if weights.lambda_kl <= 0:
        return 0.0
    return weights.lambda_kl / weights.lambda_e if weights.lambda_e > 0 else 1.0


@dataclass(order=True)
class _Node:
    tier: int                                  # 0: a relaxed solve's root, 1: a neighbour or a restart
    priority: float
    tie: int
    label: str = field(compare=False)          # kept label ("eq10", "neighbour", ...) or "restart"
    attempt: object = field(compare=False)     # relax._Attempt the sequence belongs to (None: restart)
    sequence: tuple = field(compare=False, default=())
    source: dict | None = field(compare=False, default=None)   # warm start (N, M arrays)
    waypoint: np.ndarray | None = field(compare=False, default=None)
    scored: bool = field(compare=False, default=True)          # False: priority is the lower bound only


def child_source(relaxed: dict, parent: dict, parent_sequence, changed: int, pusher: int) -> dict:
    """A warm start with (N, M) arrays (`guess.warm_start_polish`) for a sequence that differs from
    `parent_sequence` in segment `changed` only, where it uses `pusher`: the parent's polished
    solution (states, T, edge forces, speeds at p = 1) and, in the changed segment, the relaxed
    solution's twist and forces of that pusher at its own speed (p = 1)."""
    source = {key: None if relaxed[key] is None else np.array(relaxed[key], dtype=float, copy=True)
              for key in ("xi", "lam", "p", "speed")}
    source["P"], source["T"] = np.array(parent["P"], dtype=float), float(parent["T"])
    for n, m in enumerate(parent_sequence):
        if n == changed:
            source["p"][n, pusher] = 1.0
            continue
        source["xi"][n, m], source["lam"][n, m], source["p"][n, m] = parent["xi"][n, 0], parent["lam"][n, 0], 1.0
        if source["speed"] is not None:
            source["speed"][n, m] = parent["speed"][n, 0]
    return source


def warm_distance(attempt, sequence, source) -> float:
    """Goal distance of the rounded rollout (`rounded_rollout`) of a warm start: each segment's pusher
    with the source's edge forces and carried speed p * speed, over the source's T. No solve: the
    search's look-ahead at what a polish starts from."""
    rows, sequence = np.arange(len(sequence)), np.asarray(sequence, dtype=int)
    p = source["p"][rows, sequence]
    if attempt.base.cone == "exact":
        lam, speeds = source["lam"][rows, sequence], source["speed"][rows, sequence] * p
    else:
        lam, speeds = source["lam"][rows, sequence] * p[:, None], None
    durations = np.full(len(sequence), float(source["T"]) / len(sequence))
    _, states = rounded_rollout(attempt.scenario, attempt.start, sequence, lam, speeds, durations, attempt.base.cone)
    return attempt.scenario.goal_distance(states[-1], attempt.goal)


class _Search:
    """The queue, the attempts, the incumbent and the counters of one `search_plan`."""

    def __init__(self, make_attempt, neighbours: int, switch_polishes: int):
        self.make_attempt, self.switch_polishes = make_attempt, switch_polishes
        self.frontier: list[_Node] = []
        self.counter = itertools.count()
        self.attempts: list = []
        self.queued: dict = {}        # id(attempt) -> sequences queued from it
        self.children_left: dict = {}
        self.neighbours = neighbours
        self.best = None
        self.tried = 0
        self.rank = rank_by_cost if switch_polishes else rank

    def push(self, priority: float, label: str, attempt, sequence=(), source=None, waypoint=None,
             scored: bool = True, tier: int = 1) -> None:
        heapq.heappush(self.frontier, _Node(tier, priority, next(self.counter), label, attempt, tuple(sequence),
                                            source, waypoint, scored))

    def queue(self, label: str, attempt, sequence, source, tier: int = 1) -> None:
        """Queues a sequence at its `score`, lazily: at the score's first term (`sequence_score`), a lower
        bound, and the look-ahead added when the node first comes to the front (`pop`)."""
        self.push(sequence_score(sequence, attempt.scores, switch_nats(attempt.scenario.weights)), label,
                  attempt, sequence, source, scored=False, tier=tier)

    def pop(self, reached: bool) -> _Node | None:
        """The front node by `score` (None once the queue is empty). A node queued at its lower bound gets
        its look-ahead when it first comes to the front and goes back under its own tie: as the look-ahead
        is >= 0, nodes come out in the order of their full scores, as if each had been scored when queued,
        and only the nodes that come to the front pay for a rollout. One that comes to the front when it
        could never be polished (`spent`) is dropped unscored."""
        while self.frontier:
            node = heapq.heappop(self.frontier)
            if node.scored:
                return node
            if self.spent(node, reached):
                continue
            node.priority += self.look_ahead(node.attempt, node.sequence, node.source)
            node.scored = True
            heapq.heappush(self.frontier, node)
        return None

    def spent(self, node: _Node, reached: bool) -> bool:
        """Whether a node would be skipped whenever it came to the front: a neighbour of an attempt whose
        `neighbours` polishes are used up, in a search that stops at the first plan reaching the goal
        (with switch_polishes > 0 a reached plan makes neighbours polishable again)."""
        return (node.label == "neighbour" and not reached and self.switch_polishes == 0
                and self.children_left[id(node.attempt)] <= 0)

    def look_ahead(self, attempt, sequence, source) -> float:
        """log(d / epsilon), at least 0, of the rounded rollout of the warm start itself (`warm_distance`)."""
        distance = warm_distance(attempt, sequence, source) / attempt.scenario.problem.epsilon
        return math.log(max(distance, 1.0))

    def score(self, attempt, sequence, source) -> float:
        """The priority of a sequence warm-started from `source`: `sequence_score` plus `look_ahead`."""
        return (sequence_score(sequence, attempt.scores, switch_nats(attempt.scenario.weights))
                + self.look_ahead(attempt, sequence, source))

    def offer(self, plan) -> None:
        if plan is not None and (self.best is None or self.rank(plan) < self.rank(self.best)):
            self.best = plan

    def open(self, waypoint, constant_sequences: int):
        """A relaxed solve (raises SolveError) and its roots queued; returns the attempt."""
        a = self.make_attempt(waypoint)
        self.offer(solve_relaxed(a))
        self.attempts.append(a)
        self.queued[id(a)], self.children_left[id(a)] = set(), self.neighbours
        chosen = np.argmax(a.relaxed["p"], axis=1)
        for label, source, sequence in root_candidates(a.relaxed, chosen, a.blend, a.base.cone, constant_sequences):
            self.queued[id(a)].add(sequence)
            if label == "eq10":
                self.push(-math.inf, label, a, sequence, source, tier=0)
            else:
                self.queue(label, a, sequence, source, tier=0)
        if a.warm is not None:
            # The given plan's own sequence, from the given plan: next after the Eq. 10 rounding.
            sequence = tuple(int(m) for m in a.warm["sequence"])
            if sequence not in self.queued[id(a)]:
                self.queued[id(a)].add(sequence)
                self.push(-math.inf, "warm", a, sequence, a.warm, tier=0)
        return a

    def expand(self, node: _Node, plan: dict, polished: dict) -> None:
        """Queues the sequences one segment from a polished node that missed the goal."""
        a = node.attempt
        for n, m, sequence in one_segment_changes(node.sequence, a.relaxed["p"].shape[1]):
            if sequence in self.queued[id(a)]:
                continue
            self.queued[id(a)].add(sequence)
            source = child_source(a.relaxed, polished, node.sequence, n, m)
            self.queue("neighbour", a, sequence, source)

    def fewer_switches(self, node: _Node, polished: dict) -> None:
        """Queues the sequences next to a reached plan with fewer switches, warm-started from it."""
        a = node.attempt
        for sequence in fewer_switch_sequences(node.sequence, a.scores, self.switch_polishes):
            changed = next(n for n, (x, y) in enumerate(zip(sequence, node.sequence)) if x != y)
            source = child_source(a.relaxed, polished, node.sequence, changed, sequence[changed])
            self.queue("fewer-switches", a, sequence, source)


def search_plan(make_attempt, scenario, checked, *, restarts: int, seed: int, neighbours: int,
                switch_polishes: int, constant_sequences: int) -> tuple[dict, dict]:
    """The search of the module doc; make_attempt(waypoint) -> relax._Attempt (with the shared Clock).
    Returns `relax.finish`'s (plan, info). Raises SolveError when the first relaxed solve fails."""
    s = _Search(make_attempt, neighbours, switch_polishes)
    first = s.open(None, constant_sequences)
    clock = first.clock
    waypoints = restart_waypoints(scenario, checked.start, checked.goal, restarts, np.random.default_rng(seed))
    head = s.score(first, np.argmax(first.relaxed["p"], axis=1), first.relaxed)
    for k, waypoint in enumerate(waypoints):
        s.push(head + RESTART_NATS * (k + 1), "restart", None, waypoint=waypoint)
    # The relaxed solve's plain rounding may already reach the goal (from a warm start it often does).
    reached, switch_left = bool(s.best["reached"]), switch_polishes
    if reached and switch_polishes == 0:
        s.frontier.clear()
    while not clock.exhausted():
        node = s.pop(reached)
        if node is None:
            break
        stage = "relaxed solve (restart)" if node.label == "restart" else f"polish {node.label}"
        clock.report(stage, s.tried, s.best["goal_distance"])
        if reached:
            # Improving a reached plan: only sequences whose switches alone cost less than it (Eq. 6a
            # charges lambda_kl each, every other term is >= 0: a bound), up to switch_polishes.
            if node.label == "restart" or scenario.weights.lambda_kl * switch_count(node.sequence) >= \
                    plan_cost(s.best):
                continue
            if switch_left <= 0:
                break
            switch_left -= 1
        if node.label == "restart":
            try:
                s.open(node.waypoint, 0)
            except SolveError:
                pass
            continue
        a = node.attempt
        if node.label == "neighbour" and not reached:
            if s.children_left[id(a)] <= 0:
                continue
            s.children_left[id(a)] -= 1
        plan, polished = polish_sequence(a, node.label, node.source, node.sequence)
        s.tried += 1
        if plan is None:
            continue
        s.offer(plan)
        if plan["reached"]:
            reached = True
            if switch_polishes == 0:
                break
            s.fewer_switches(node, polished)
        elif not reached:
            s.expand(node, plan, polished)
    for a in s.attempts:
        if a.plans and a.info.get("polish_status"):
            a.plans[0]["polish_status"] = a.info["polish_status"]
    return finish(s.best, s.attempts, s.tried)
