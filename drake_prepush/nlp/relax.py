"""Solve the entropy-relaxed NLP, round it (Eq. 10), polish it, and roll the rounded plan out.

Pipeline of `plan_nlp` (each step's time is reported; build apart from solve):

1. build (or reuse: one program per scenario, N, variable set and options) the
   program of `drake_prepush.nlp.program`, and pin the start and goal;
2. the paper's initial guess: states linearly interpolated from start to goal,
   finite-difference twists (P_{n+1} - P_n) / delta, uniform p. The exact cone
   cannot hold the same twist for every pusher, so each pusher starts at its
   exact-cone push best aligned with that twist, at the same speed;
3. stage 1 (ours, not the paper's): the same program without the entropy and
   KL terms, a pure blend, warm start for stage 2. At uniform p the entropy
   term outweighs the goal term tenfold, so without it the single solve makes
   p one-hot first and keeps whichever pusher is nearest;
4. stage 2: Eq. 14 with SNOPT (default) or IPOPT; the status reported is the
   solver's own SolutionResult name (loose tolerance: it only picks pushers);
5. rounding (Eq. 10): p_n* = argmax_m p_n^m; polish (on by default): re-solve
   with those pushers fixed (p = 1), warm-started, resumed once if stopped by
   the iteration limit. If that sequence does not reach the goal, fallback
   roundings are polished in turn: argmax of p * speed (the pusher that
   carried the step), the single-pusher sequences (up to `constant_sequences`,
   the pushers that carried most of the blend first: no switch, and the
   entropy term often settles on one pusher, not always one that can reach)
   and the two argmaxes of the stage-1 blend; then up to
   `neighbours` sequences one segment away from those (`neighbour_sequences`),
   each from the paper's initial guess. The plan's `kept` says which was
   executed ("rounded", "polished-eq10", "polished-neighbour", ...);
6. while the plan does not reach the goal, up to `restarts` more attempts from
   paths through waypoints (`restart_waypoints`);
7. rollout of the rounded plan from the start: each executed twist is rebuilt
   at the state the rounded plan actually reaches, as the stable push whose
   pusher force has the direction of the solver's edge forces (exact cone,
   `rounded_rollout`), so it is in the cone by construction; `plan.make_plan`
   rolls out, measures the exact goal distance and runs the independent
   checks. A plan is `reached` only if that rounded rollout is within epsilon
   and passes every check.

Modules: `options` (what to build), `program` and `blocks` (the build), `solver` (solver runs and the
program cache), `guess` (initial guesses), `rounding` (Eq. 10 and the candidate sequences); this one
runs the pipeline.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field, replace

import numpy as np

from drake_prepush.errors import InputError
from drake_prepush.files import quote
from drake_prepush.nlp.guess import initial_guess, restart_waypoints, sharpen_probabilities, warm_start_polish
from drake_prepush.nlp.options import VARIABLE_SETS, Options
from drake_prepush.nlp.rounding import fewer_switch_sequences, polish_candidates, rounded_rollout
from drake_prepush.nlp.solver import SolveError, SolverSettings, cached_program, run
from drake_prepush.plan import make_plan, plan_cost, problem
from drake_prepush.scenario import Scenario

BLEND_ITERATIONS = 30   # major iterations of the stage-1 blend (a warm start only)
NEIGHBOURS = 12         # polishes of pusher sequences one segment from the roundings (`neighbour_sequences`)
CONSTANT_SEQUENCES = 4  # polishes of single-pusher sequences when the Eq. 10 rounding misses (`plan_nlp`)
CONSTANT_MAJOR_ITERATIONS = 100  # their SNOPT major-iteration limit (no resume)
SWITCH_POLISHES = 0     # after a plan reaches the goal: polishes of sequences with fewer switches next to it
                        # (off by default: it would mask the KL term's own effect, `prepush experiment switching`)


def plan_nlp(scenario: Scenario, start=None, goal=None, *, steps: int | None = None,
             variables: str = "xi-p-P-T", solver: str = "snopt", horizon_s: float | None = None,
             polish: bool = True, restarts: int = 3, seed: int = 0, settings: SolverSettings | None = None,
             options: Options | None = None, neighbours: int = NEIGHBOURS,
             switch_polishes: int = SWITCH_POLISHES,
             constant_sequences: int = CONSTANT_SEQUENCES) -> tuple[dict, dict]:
    """Plans with the entropy-relaxed NLP; returns (plan dict, info dict).

    start, goal: (3,) states (default: the scenario's problem). steps: N.
    The first attempt uses the paper's initial guess; while the rounded plan
    does not reach the goal, up to `restarts` more attempts start from a path
    through a waypoint (`restart_waypoints`: convex-piece centres of a non-convex
    pad region, then points drawn from it, seeded by `seed`). Within an attempt,
    when no rounding reaches the goal, up to `neighbours` pusher sequences one
    segment away from them are polished too (`neighbour_sequences`); before the
    blend's roundings, up to `constant_sequences` single-pusher sequences (default 4:
    every pusher of the bundled scenarios, most carried in the blend first; first attempt
    only, at most CONSTANT_MAJOR_ITERATIONS major iterations each). Once a plan
    reaches the goal, up to `switch_polishes` (default 0) sequences next to it with
    fewer pusher switches are polished as well (`fewer_switch_sequences`), and of
    the plans that reach the goal the one of lowest Eq. 6a cost is kept. Every
    attempt's time counts in solve_time_s.
    info: build and solve times (relaxed, polish), the solver statuses, the
    relaxed probabilities and cost terms, max_p (per segment), attempts, and
    whether the polished or the plainly rounded plan was kept.
    Raises SolveError when the first relaxed solve returns no usable point.
    """
    if isinstance(neighbours, bool) or int(neighbours) != neighbours or neighbours < 0:
        raise InputError(f"neighbours = {quote(neighbours)}: expected an integer >= 0")
    if isinstance(switch_polishes, bool) or int(switch_polishes) != switch_polishes or switch_polishes < 0:
        raise InputError(f"switch_polishes = {quote(switch_polishes)}: expected an integer >= 0")
    if isinstance(constant_sequences, bool) or int(constant_sequences) != constant_sequences or constant_sequences < 0:
        raise InputError(f"constant_sequences = {quote(constant_sequences)}: expected an integer >= 0")
    if variables not in VARIABLE_SETS:
        raise InputError(f"variables {quote(variables)}: expected one of {', '.join(VARIABLE_SETS)}")
    checked = problem(scenario, start, goal, steps)
    start, goal, steps = checked.start, checked.goal, checked.steps
    settings = replace(settings or SolverSettings(), solver=solver)
    base = options or Options()
    base = replace(base, variables=variables, num_steps=steps, horizon_s=horizon_s or base.horizon_s,
                   pushers=None)
    rng = np.random.default_rng(seed)
    waypoints = restart_waypoints(scenario, start, goal, max(0, int(restarts)), rng)
    best, info, spent = None, None, {"solve": 0.0, "build": 0.0, "cpu": 0.0}
    for attempt in range(1 + len(waypoints)):
        waypoint = None if attempt == 0 else waypoints[attempt - 1]
        try:
            attempt_state = _Attempt(scenario, start, goal, steps, variables, solver, base, settings, waypoint)
            plan, attempt_info = _plan_once(attempt_state, polish, neighbours=neighbours,
                                            switch_polishes=switch_polishes,
                                            # single-pusher fallbacks on the first attempt only
                                            constant_sequences=constant_sequences if attempt == 0 else 0)
        except SolveError:
            if attempt == 0:
                raise
            continue
        spent["solve"] += plan["solve_time_s"]
        spent["build"] += plan["build_time_s"]
        spent["cpu"] += attempt_info["relaxed_cpu_s"] + attempt_info["polish_cpu_s"]
        rank = _rank_by_cost if switch_polishes else _rank
        if best is None or rank(plan) < rank(best):
            best, info = plan, attempt_info
        if best["reached"]:
            break
    info["attempts"] = attempt + 1
    best["attempts"] = attempt + 1
    best["solve_time_s"] = info["solve_time_s"] = float(spent["solve"])
    best["build_time_s"] = info["build_time_s_total"] = float(spent["build"])
    best["solve_cpu_s"] = info["solve_cpu_s"] = float(spent["cpu"])
    return best, info




def _rank(plan):
    return (not plan["reached"], "check_failures" in plan, plan["goal_distance"])


def _rank_by_cost(plan):
    """As _rank, but plans that reach the goal by their Eq. 6a cost (goal distance, path,
    switches: plan.plan_cost), used with switch polishes."""

    reached = plan["reached"]
    return (not reached, "check_failures" in plan, plan_cost(plan) if reached else plan["goal_distance"])


def _same(plan, sequence) -> bool:
    return tuple(segment["pusher"] for segment in plan["segments"]) == tuple(sequence)


@dataclass
class _Attempt:
    """One attempt of `plan_nlp`: its problem, the relaxed solution, the plans made so far and `info`."""

    scenario: Scenario
    start: np.ndarray
    goal: np.ndarray
    steps: int
    variables: str
    solver: str
    base: Options
    settings: SolverSettings
    waypoint: np.ndarray | None
    status: str = ""
    relaxed: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)
    plans: list = field(default_factory=list)
    scores: np.ndarray | None = None   # (N, M) p that ranks changed segments: the blend's, else the relaxed

    def candidate(self, pushers, lam, speeds, horizon, label, extra_status) -> dict:
        """The plan of one pusher sequence: its rounded rollout, checked (plan.make_plan)."""
        durations = np.full(self.steps, horizon / self.steps)
        twists, _ = rounded_rollout(self.scenario, self.start, pushers, lam, speeds, durations, self.base.cone)
        return make_plan(self.scenario, self.start, self.goal, method="nlp", solver=self.solver,
                         status=self.status, solve_time_s=0.0, pushers=pushers, twists=twists,
                         durations=durations, probabilities=self.relaxed["p"],
                         extra={"variables": self.variables, "relaxed_status": self.status,
                                "polish_status": extra_status, "kept": label,
                                "horizon_s": float(horizon), "force_margin": float(self.base.force_margin)})


def _solve_relaxed(a: _Attempt) -> dict | None:
    """Stages 1 and 2 (the blend, then Eq. 14); fills a.relaxed, a.status and a.info, returns the blend's
    solution (None without the blend or when it returned no finite point)."""
    scenario, base, settings = a.scenario, a.base, a.settings
    program, build_time = cached_program(scenario, base)
    program.set_problem(a.start, a.goal)
    initial_guess(program, a.start, a.goal, a.waypoint)
    solve_time = relaxed_cpu = 0.0
    blend_solution = None
    if "entropy" in program.terms:
        # Stage 1 without the entropy and KL terms: at uniform p the entropy term (lambda_e N log M)
        # outweighs the goal term by an order of magnitude, so a single solve makes p one-hot
        # first and settles on whatever pusher is nearest; the blend solved first shows which
        # pushers move the pad towards the goal, and stage 2 (the full Eq. 14) starts from it.
        weights = dataclasses.replace(scenario.weights, lambda_e=0.0, lambda_kl=0.0)
        blend, blend_build = cached_program(scenario.with_changes(weights=weights), base)
        blend.set_problem(a.start, a.goal)
        blend.prog.SetInitialGuessForAllVariables(program.prog.initial_guess())
        blend_result, blend_time, blend_cpu = run(blend, replace(settings, major_iterations=BLEND_ITERATIONS),
                                                  "blend")
        build_time += blend_build
        solve_time += blend_time
        relaxed_cpu += blend_cpu
        x = blend_result.get_x_val()
        if np.all(np.isfinite(x)):
            program.prog.SetInitialGuessForAllVariables(x)
            blend_solution = blend.solution(blend_result)
            sharpen_probabilities(program, blend_solution)
    result, stage_time, stage_cpu = run(program, settings, "relaxed")
    solve_time += stage_time
    relaxed_cpu += stage_cpu
    a.status = status = result.get_solution_result().name
    a.info = {"variables": a.variables, "solver": a.solver, "num_steps": a.steps, "build_time_s": build_time,
              "relaxed_solve_time_s": solve_time, "relaxed_status": status, "polish_status": None,
              "polish_build_time_s": 0.0, "polish_solve_time_s": 0.0, "kept": "rounded",
              "relaxed_cpu_s": relaxed_cpu, "polish_cpu_s": 0.0}
    a.relaxed = relaxed = program.solution(result)
    if not np.all(np.isfinite(relaxed["xi"])) or not np.all(np.isfinite(relaxed["p"])):
        raise SolveError(f"the {a.solver} solve returned no usable point (status {status})")
    return blend_solution


def _polish(a: _Attempt, label: str, source: dict | None, sequence: tuple) -> str:
    """Polishes one pusher sequence (p = 1), appends its plans to a.plans; returns the status(es).

    Warm-started from `source` (a relaxed solution) or, without one, from the paper's initial guess
    as the relaxed solve was. Resumed once when stopped by the iteration limit short of the goal,
    except a single-pusher fallback: a guess that either reaches the goal quickly or cannot (that
    pusher's cone does not lead there), so it also gets fewer iterations.
    """
    info = a.info
    polisher, polish_build = cached_program(a.scenario, replace(a.base, pushers=sequence))
    polisher.set_problem(a.start, a.goal)
    if source is None:
        initial_guess(polisher, a.start, a.goal, a.waypoint)
    else:
        warm_start_polish(polisher, source, sequence, a.start, a.goal)
    fallback = label == "constant"
    polish_settings = a.settings.for_polish()
    if fallback:
        polish_settings = replace(polish_settings, major_iterations=min(
            polish_settings.major_iterations, CONSTANT_MAJOR_ITERATIONS))
    polish_result, polish_time, polish_cpu = run(polisher, polish_settings, "polish")
    status = polish_result.get_solution_result().name
    statuses = status
    info["polish_build_time_s"] += polish_build
    info["polish_solve_time_s"] += polish_time
    info["polish_cpu_s"] += polish_cpu
    for resume in range(2):
        polished = polisher.solution(polish_result)
        if not np.all(np.isfinite(polished["lam"])):
            break
        speeds = None if polished["speed"] is None else polished["speed"][:, 0]
        a.plans.append(a.candidate(np.array(sequence), polished["lam"][:, 0], speeds, polished["T"],
                                   f"polished-{label}", status))
        if a.plans[-1]["reached"] or status != "kIterationLimit" or resume == 1 or fallback:
            break
        # Stopped by the iteration limit short of the goal: resume once from where it stopped.
        polisher.prog.SetInitialGuessForAllVariables(polish_result.get_x_val())
        polish_result, polish_time, polish_cpu = run(polisher, a.settings.for_polish(), "polish")
        status = polish_result.get_solution_result().name
        statuses += f"+{status}"
        info["polish_solve_time_s"] += polish_time
        info["polish_cpu_s"] += polish_cpu
    return statuses


def _polish_candidates(a: _Attempt, candidates: list, switch_polishes: int) -> None:
    """Polishes the candidates in order until a plan reaches the goal; then only the sequences next to
    it with fewer switches (up to `switch_polishes`, Eq. 6a charges lambda_kl per switch and the rounding
    of p often keeps a needless one), each from the relaxed solution and, failing that, from the paper's
    guess. A sequence is polished once (a guess-started one once more unless one reached already)."""
    tried, statuses = set(), []
    queue, pruned = list(candidates), False
    while queue:
        label, source, sequence = queue.pop(0)
        sequence = tuple(int(m) for m in sequence)
        key = (sequence, "guess") if label == "fewer-switches-guess" else sequence
        if key in tried or (key != sequence and any(p["reached"] and _same(p, sequence) for p in a.plans)):
            continue
        tried.add(key)
        statuses.append(_polish(a, label, source, sequence))
        if a.plans[-1]["reached"] and not pruned:
            # The first plan that reaches the goal ends the search for one; of those reaching it
            # the plan of lowest Eq. 6a cost is kept (_rank_by_cost).
            pruned = True
            fewer = fewer_switch_sequences(sequence, a.scores, switch_polishes)
            starts = (("fewer-switches", a.relaxed), ("fewer-switches-guess", None))
            queue = [(name, start_from, s) for s in fewer for name, start_from in starts]
    a.info["polish_status"] = "/".join(statuses)
    a.plans[0]["polish_status"] = a.info["polish_status"]


def _plan_once(a: _Attempt, polish: bool, neighbours: int = 0, switch_polishes: int = 0,
               constant_sequences: int = 0):
    """One attempt: the relaxed solve, its Eq. 10 rounding and (with `polish`) the polished candidates;
    returns the best plan and info."""
    steps, base = a.steps, a.base
    blend_solution = _solve_relaxed(a)
    relaxed, info = a.relaxed, a.info
    chosen = np.argmax(relaxed["p"], axis=1)                        # Eq. 10
    info.update({"probabilities": relaxed["p"], "max_p": relaxed["p"].max(axis=1),
                 "relaxed_terms": relaxed["terms"], "relaxed_T_s": relaxed["T"], "chosen": chosen.tolist()})
    rows = np.arange(steps)
    # The relaxed step was p * xi; executing xi alone (p = 1) keeps that displacement by
    # scaling the speed (exact cone) or the edge weights (polyhedral) by p.
    p_chosen = relaxed["p"][rows, chosen]
    if base.cone == "exact":
        lam_chosen, speeds = relaxed["lam"][rows, chosen], relaxed["speed"][rows, chosen] * p_chosen
    else:
        lam_chosen, speeds = relaxed["lam"][rows, chosen] * p_chosen[:, None], None
    a.plans.append(a.candidate(chosen, lam_chosen, speeds, relaxed["T"], "rounded", None))
    if polish:
        a.scores = (blend_solution or relaxed)["p"]   # the blend's p has not been driven one-hot
        candidates = polish_candidates(relaxed, chosen, blend_solution, base.cone, constant_sequences, neighbours)
        _polish_candidates(a, candidates, switch_polishes)
        if blend_solution is not None:
            info["blend_probabilities"] = blend_solution["p"]
    # Keep the polished plan if it is valid (or better), else the plainly rounded one.
    best = min(a.plans, key=_rank_by_cost if switch_polishes else _rank)
    solve_time = info["relaxed_solve_time_s"]
    total = info["build_time_s"] + solve_time + info["polish_build_time_s"] + info["polish_solve_time_s"]
    best["solve_time_s"] = float(solve_time + info["polish_solve_time_s"])
    best["build_time_s"] = float(info["build_time_s"] + info["polish_build_time_s"])
    info["kept"] = best["kept"]
    info["total_time_s"] = total
    info["solve_time_s"] = best["solve_time_s"]
    info["goal_distance"] = best["goal_distance"]
    info["reached"] = best["reached"]
    return best, info
