"""Re-planning execution (ExecutionConfig mode "replan"): the remainder of a plan planned again from the
measured in-grasp pose.

The executor (drake_prepush.systems.execute) runs each push as in closed mode (aimed at the segment's
end state from the measured pose), and

* during a push, watches the measured pose: when it leaves a tube of `Replanning.tube_m` (goal-distance
  units) around the push's straight path (`tube_deviation`), the push stops (the arm relaxed where it
  is) and the remainder, this segment included, is re-planned ("tube");
* after each push (and its corrections), re-plans the remaining segments from the measured pose
  ("segment end"); after the last one, while the measured pose misses the goal by more than the
  scenario's epsilon, plans `finish_steps` more segments ("finish").

A re-plan (`plan_remainder`) is `drake_prepush.nlp.plan_nlp` on the planner's (nominal) scenario from
the measured pose (`planning_start`: its nearest pose in the pad region when a slip has taken the
pad a little off it) to the goal with as many steps as segments remain, restarts 0 and the robustness
margin `force_margin` on the pushers' edge forces (then half of it, then none, while the plan misses
the goal), within `budget_s`. A plan that reaches the goal (within epsilon, by the planner's model)
inside the budget is then judged against keeping the remaining plan (`judge`): both are predicted
the same way, by the planner's model, as the executor would run them from the measured pose
(`predict`: each push commanded straight to its segment's end state, the last to the goal, moving
the pad by its in-cone part), and the new plan replaces the remainder unless the remainder's
prediction is better (`Prediction.key`: reaching the goal, then the smallest edge force fraction of
its pushes up to `force_margin`, then fewer pusher switches, then the distance when missing). So a
plan whose last push, aimed at the goal rather than at its own end, leaves its cone, or that adds a
switch (a transfer, where the held object creeps), does not replace a remainder without those
faults. A tie takes the new plan: on 20 friction runs (4 objects x 5 pairs) keeping the remainder on
ties left re-planning where the corrections end (9 of 40 re-plans accepted), and accepting them
ended nearer the goal in 11 of the 12 runs where the two rules differed (by 1e-6 to 2.4e-4).
Otherwise the executor keeps the remaining plan and today's corrections (closed mode), and after a
tube re-plan that is not accepted it corrects the stopped push towards its end state. Every re-plan
is recorded (ExecutionResult.replans: simulated time, trigger, measured pose, the sequence before and
after, planning time, outcome, both predictions). The simulated clock stands still while the planner
runs: planning time is wall time, reported apart from the simulated time
(ExecutionResult.planning_time_s).

Each re-plan is first planned from plan_nlp's own initial guess; when that plan misses the goal, runs
over the budget or is kept out by `judge`, it is planned again warm-started from the remaining plan
(plan_nlp's warm_start, `Replanning.warm_start`; the finish has no remainder): the remainder as the
executor would run it from the planning start (`reaimed`: each twist re-aimed at its segment's end
state, the last at the goal), resampled by plan_nlp onto the re-plan's segments, its sequence
polished first. Warm-started first, a re-plan mostly gave the remainder back: on 12 friction runs
(4 objects x 3 pairs) every re-plan was accepted, 7 runs ended within 2 % of the corrections' final
distance (median 2.35e-4, corrections 2.29e-4), while from plan_nlp's own guess the same runs ended
at a median of 1.85e-4 (0.38 s median planning per run, 0.21 s warm-started). What is left of the
budget is passed to plan_nlp (`budget_s`, checked between its solves), and a plan that still took
longer than the budget is discarded.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import numpy as np

from drake_prepush.errors import PrepushError
from drake_prepush.scenario import Scenario

TRIGGERS = ("segment end", "tube", "finish")
MARGIN_STEP = 0.025                     # force margins are compared in steps of this (a tenth of the axis' 0.25)


@dataclass(frozen=True)
class Replanning:
    tube_m: float = 2e-3                # goal-distance units: the push's straight path +- this
    budget_s: float = 10.0              # wall time per re-plan; a slower plan is discarded
    max_replans: int = 8                # per run, all triggers together
    finish_steps: int = 2               # segments planned after the last one when the goal is missed
    force_margin: float = 0.1           # Options.force_margin of the re-plans (experiments.simulation's)
    restarts: int = 0
    warm_start: bool = True             # when the re-plan from plan_nlp's own guess is not accepted, plan again
                                        # warm-started from the remaining plan (`reaimed`, `_best_plan`)


@dataclass
class ReplanRecord:
    sim_time_s: float
    trigger: str                        # one of TRIGGERS
    measured: list                      # (x, z, theta) measured
    start: list                         # the re-plan's start: measured, or its nearest pose the planner takes
    before: list                        # pusher names of the remaining segments
    after: list                         # pusher names of the new segments ([] when not accepted)
    steps: int
    planning_time_s: float              # wall time of plan_nlp
    planned_distance: float             # the new plan's goal distance (nan when none)
    outcome: str                        # "accepted", or why the remaining plan was kept
    predicted_kept: dict | None = None  # Prediction of keeping the remaining plan (when a new plan was judged)
    predicted_new: dict | None = None   # Prediction of the (last judged) new plan
    warm_start: bool = False            # the accepted plan is the one warm-started from the remainder

    def to_dict(self) -> dict:
        return asdict(self)


def tube_deviation(scenario: Scenario, state, start, end) -> float:
    """Goal distance from `state` to the straight path from `start` to `end` (its nearest point in the
    goal metric's weights)."""
    weights = scenario.weights
    metric = np.array([weights.lambda_s, weights.lambda_s, weights.lambda_theta])
    a, b, p = (np.asarray(v, float) for v in (start, end, state))
    span = (b - a) * metric
    length = float(span @ span)
    tau = 0.0 if length == 0 else float(np.clip(((p - a) * metric) @ span / length, 0.0, 1.0))
    return weights.goal_distance(p, a + tau * (b - a))


def planning_start(model: Scenario, measured) -> np.ndarray:
    """The measured pose, or, when the pad has left the pad region (it overhangs the object by a
    fraction of a mm after a slip) or |theta| its limit, the nearest pose the planner accepts."""
    from shapely.geometry import Point
    from shapely.ops import nearest_points

    state = np.array(measured, float)
    region = model.pad_region
    if not region.contains(state[None, :2])[0]:
        inner = region.shape.buffer(-1e-5)
        nearest = nearest_points(inner if not inner.is_empty else region.shape, Point(state[:2]))[0]
        state[:2] = (nearest.x, nearest.y)
    limit = model.problem.theta_limit_rad
    state[2] = float(np.clip(state[2], -limit, limit))
    return state


def _plan_kwargs(settings: Replanning, margin: float, left_s: float, warm) -> dict:
    from drake_prepush.nlp import Options
    return {"restarts": settings.restarts, "options": Options(force_margin=margin), "budget_s": left_s,
            "warm_start": warm if settings.warm_start else None}


def reaimed(measured, goal, segments, goal_last: bool = True) -> list | None:
    """The remaining `segments` (still ones left out) as the executor runs them from `measured`, as
    segment dicts (pusher, twist, duration_s) for plan_nlp's warm_start: each push's twist re-aimed from
    where the previous one ended to its end state (the last one to `goal` when `goal_last`), over its
    planned duration. None when no segment moves the pad."""
    active = [s for s in segments if not still(s)]
    state, warm = np.asarray(measured, float), []
    for number, segment in enumerate(active, 1):
        target = np.asarray(goal, float) if goal_last and number == len(active) else segment.end_state
        warm.append({"pusher": int(segment.pusher), "twist": ((target - state) / segment.duration_s).tolist(),
                     "duration_s": float(segment.duration_s)})
        state = target
    return warm or None


def plan_remainder(model: Scenario, measured, goal, steps: int, settings: Replanning, warm=None):
    """(new segments or None, planning time s, planned distance, outcome): a re-plan from `measured`,
    warm-started from `warm` (segment dicts, `reaimed`; None: plan_nlp's own initial guess) when
    settings.warm_start. As experiments.simulation.plan_pair: with `force_margin`, then half of it,
    then none, while the plan does not reach the goal and the budget lasts; the best plan is judged."""
    from drake_prepush.nlp import plan_nlp
    from drake_prepush.plan import executable_plan

    began, best, failure = time.perf_counter(), None, ""
    for margin in dict.fromkeys((settings.force_margin, 0.5 * settings.force_margin, 0.0)):
        left = settings.budget_s - (time.perf_counter() - began)
        if left <= 0:
            break
        try:
            plan, _ = plan_nlp(model, np.asarray(measured, float), np.asarray(goal, float), steps=int(steps),
                               **_plan_kwargs(settings, margin, left, warm))
        except PrepushError as error:
            failure = f"planner failed: {str(error).splitlines()[0]}"
            continue
        if best is None or (not plan["reached"], plan["goal_distance"]) < (not best["reached"], best["goal_distance"]):
            best = plan
        if best["reached"]:
            break
    spent = time.perf_counter() - began
    if best is None:
        return None, spent, float("nan"), failure or f"over budget ({spent:.1f} s > {settings.budget_s:g} s)"
    distance = float(best["goal_distance"])
    if spent > settings.budget_s:
        return None, spent, distance, f"over budget ({spent:.1f} s > {settings.budget_s:g} s)"
    if not best["reached"] or not best["segments"]:
        return None, spent, distance, f"does not reach the goal (planned d = {distance:.1e})"
    return executable_plan(best, "<re-plan>").segments, spent, distance, "accepted"


@dataclass(frozen=True)
class Prediction:
    """What the planner's model predicts of executing `segments` from the measured pose as the executor
    does (`predict`): each push commanded straight from where the previous one ended to its segment's
    end state (the last one to the goal), moving the pad by its in-cone part (correction.in_cone)."""
    distance: float                     # goal distance after the last push
    margin: float                       # smallest edge force fraction of the commanded pushes
                                        # (mechanics.edge_force_fraction: 0.25 on the cone's axis, 0 on
                                        # its boundary, -inf outside); inf when there is no push
    switches: int                       # pusher changes, from the pusher the object is on

    def key(self, epsilon: float, enough_margin: float) -> tuple:
        """Smaller is better: reaching the goal (within epsilon) first, then the force margin up to
        `enough_margin` (a push that far inside its cone survives the friction mismatch it is planned
        for), then fewer switches (each a transfer, where the held object creeps), then, when the goal
        is missed, the distance (within epsilon the last push's corrections decide, not the prediction)."""
        margin = round(min(self.margin, enough_margin) / MARGIN_STEP) if self.margin > -np.inf else -np.inf
        missed = self.distance > epsilon
        return (missed, -margin, self.switches, self.distance if missed else 0.0)

    def to_dict(self) -> dict:
        return asdict(self)


def predict(model: Scenario, measured, goal, segments, on_pusher: int | None, goal_last: bool = True,
            cone: str = "either") -> Prediction:
    """The Prediction of executing `segments` (still ones skipped) from `measured`, the object on
    `on_pusher`'s face (None: on none); the last push aims at `goal` when `goal_last` (closed mode's
    last_target "goal"), else at its end state."""
    from drake_prepush.mechanics import edge_force_fraction
    from drake_prepush.systems.correction import in_cone

    state, margin, switches, at = np.asarray(measured, float), np.inf, 0, on_pusher
    active = [s for s in segments if not still(s)]
    for number, segment in enumerate(active, 1):
        target = np.asarray(goal, float) if goal_last and number == len(active) else segment.end_state
        delta = target - state
        if not np.any(delta):
            continue
        fraction = edge_force_fraction(model, segment.pusher, state[:2], delta)
        margin = min(margin, fraction)
        state = target if fraction >= 0 else state + in_cone(model, segment.pusher, state, delta, cone)
        switches += at is not None and segment.pusher != at
        at = segment.pusher
    return Prediction(distance=float(model.weights.goal_distance(state, goal)), margin=float(margin),
                      switches=int(switches))


def still(segment) -> bool:
    """True when the segment plans no motion of the pad (its twist is zero)."""
    return not np.any(np.asarray(segment.twist, float) * segment.duration_s)


def active_count(segments) -> int:
    """The segments that move the pad (still ones are skipped by the executor)."""
    return sum(not still(s) for s in segments)


def judge(executor, measured, goal, kept: list, new, on_pusher: int) -> tuple[bool, Prediction, Prediction]:
    """(accept the new segments, prediction of keeping `kept`, of the new ones): the new plan replaces
    the remainder unless the planner's model predicts the remainder does better (Prediction.key), both
    judged from the measured pose as the executor would run them. A tie takes the new plan, planned
    from where the object is (keeping the remainder on ties made re-planning no better than the
    corrections: module docstring)."""
    model, config = executor.model, executor.config
    goal_last = config.last_target == "goal"
    keep = predict(model, measured, goal, kept, on_pusher, goal_last, config.corrections.cone)
    fresh = predict(model, measured, goal, new, on_pusher, goal_last, config.corrections.cone)
    keys = [p.key(model.problem.epsilon, config.replanning.force_margin) for p in (fresh, keep)]
    return keys[0] <= keys[1], keep, fresh


def _best_plan(executor, start, measured, goal, steps: int, remainder: list, on_pusher: int) -> dict:
    """The re-plan from plan_nlp's own initial guess and, when that one misses the goal, runs over the
    budget or is kept out by `judge`, the re-plan warm-started from the remainder (`reaimed`), within
    what is left of the budget: the first that `judge` accepts. A dict of ReplanRecord's fields."""
    from dataclasses import replace

    settings = executor.config.replanning
    warm = reaimed(start, goal, remainder, executor.config.last_target == "goal")
    sources = [None] + ([warm] if settings.warm_start and warm else [])
    found = {"segments": None, "planning_time_s": 0.0, "planned_distance": float("nan"), "warm_start": False,
             "predicted_kept": None, "predicted_new": None}
    outcomes = []
    for source in sources:
        left = settings.budget_s - found["planning_time_s"]
        if left <= 0:
            break
        segments, spent, distance, outcome = plan_remainder(executor.model, start, goal, steps,
                                                            replace(settings, budget_s=left), source)
        found["planning_time_s"] += spent
        if not np.isnan(distance):
            found["planned_distance"] = distance
        if segments is not None:
            accepted, kept, predicted = judge(executor, measured, goal, remainder, segments, on_pusher)
            found.update(predicted_kept=kept.to_dict(), predicted_new=predicted.to_dict())
            if accepted:
                found.update(segments=segments, warm_start=source is not None)
                outcomes = ["accepted"]
                break
            outcome = "kept: the remaining plan is predicted to do better"
        outcomes.append(outcome if source is None else f"warm-started: {outcome}")
    found["outcome"] = "; ".join(outcomes)
    return found


def replan(executor, goal, pending: list, trigger: str, on_pusher: int, stopped=None,
           extra_steps: int = 0) -> tuple[list, bool]:
    """(segments to execute next, accepted): re-plans the remainder from the executor's measured pose
    (`_best_plan`); the new plan's segments when `judge` prefers them to keeping `pending` (after the
    `stopped` push, to be corrected towards its target), else `pending` unchanged. Recorded in
    executor.replans. `extra_steps`: segments planned beyond `pending` (the stopped push, or the
    finish); `on_pusher`: the pusher whose face the object is on."""
    settings = executor.config.replanning
    steps = active_count(pending) + extra_steps
    if len(executor.replans) >= settings.max_replans or steps < 1:
        return pending, False
    measured = executor.in_grasp()
    start = planning_start(executor.model, measured)
    names = [p.name for p in executor.model.pushers]
    executor.phase = f"replan {len(executor.replans) + 1} ({trigger})"
    executor._record()                  # a log row at the re-plan (the simulated clock waits for it)
    found = _best_plan(executor, start, measured, goal, steps, ([stopped] if stopped else []) + pending, on_pusher)
    segments = found.pop("segments")
    executor.replans.append(ReplanRecord(
        sim_time_s=round(executor.context.get_time(), 6), trigger=trigger, measured=measured.tolist(),
        start=start.tolist(), before=[names[s.pusher] for s in pending if not still(s)],
        after=[names[s.pusher] for s in segments if not still(s)] if segments else [], steps=steps, **found))
    return (list(segments), True) if segments is not None else (pending, False)


def after_push(executor, goal, segment, report, pending: list) -> list:
    """Replan mode, after a push (report: its SegmentReport): the segments to execute next.
    A stopped push re-plans at once, else is corrected towards its target (closed mode's fallback);
    a finished one re-plans the remainder, or after the last segment the finish (module docstring)."""
    on = segment.pusher
    if report.stopped:
        pending, accepted = replan(executor, goal, pending, "tube", on, stopped=segment, extra_steps=1)
        if not accepted:
            X_WO = executor.object_pose()
            y_offset = (X_WO.inverse() @ executor.pad_pose()).translation()[1]
            report.corrections_used, _ = executor._correct(segment.pusher, np.asarray(report.target), X_WO,
                                                           y_offset, f"push {report.index} (fallback)")
            achieved = executor.in_grasp()
            report.achieved_end = achieved.tolist()
            report.deviation = executor.weights.goal_distance(achieved, segment.end_state)
        return pending
    if active_count(pending) > 0:
        return replan(executor, goal, pending, "segment end", on)[0]
    if needs_finish(executor, goal):
        return replan(executor, goal, pending, "finish", on, extra_steps=executor.config.replanning.finish_steps)[0]
    return pending


def needs_finish(executor, goal) -> bool:
    """After the last segment: the measured pose misses the goal by more than the model's epsilon."""
    model = executor.model
    return model.weights.goal_distance(executor.in_grasp(), goal) > model.problem.epsilon
