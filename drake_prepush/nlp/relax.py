"""Solve the entropy-relaxed NLP, round it (Eq. 10), polish it, and roll the rounded plan out.

Two pipelines share the steps below (`plan_nlp(pipeline=...)`):

* "paper": the paper's (Eq. 9-14, Eq. 10): one relaxed solve, its Eq. 10 rounding, one polish of that
  pusher sequence, nothing else (deterministic; what `prepush experiment` measures);
* "search" (default): the relaxed solve proposes pusher sequences and a best-first search over them
  decides (`drake_prepush.nlp.search`), every polish warm-started from its parent's polished solution,
  within an optional time budget.

Steps (each step's time is reported; build apart from solve):

1. build (or reuse: one program per scenario, N, variable set and options) the
   program of `drake_prepush.nlp.program`, and pin the start and goal;
2. the paper's initial guess: states linearly interpolated from start to goal (or through a
   waypoint, for a restart), finite-difference twists (P_{n+1} - P_n) / delta, uniform p. The exact
   cone cannot hold the same twist for every pusher, so each pusher starts at its exact-cone push
   best aligned with that twist, at the same speed;
3. stage 1 (ours, a warm start of stage 2): the same program without the entropy and KL terms, a
   pure blend. At uniform p the entropy term outweighs the goal term tenfold, so without it the
   single solve makes p one-hot first and keeps whichever pusher is nearest;
4. stage 2: Eq. 14 with SNOPT (default) or IPOPT; the status reported is the solver's own
   SolutionResult name (loose tolerance: it only picks pushers);
5. rounding (Eq. 10): p_n* = argmax_m p_n^m; polish (`_polish`): re-solve with a pusher sequence
   fixed (p = 1), warm-started, resumed once if stopped by the iteration limit short of the goal;
6. rollout of the rounded plan from the start: each executed twist is rebuilt at the state the
   rounded plan actually reaches, as the stable push whose pusher force has the direction of the
   solver's edge forces (exact cone, `rounded_rollout`), so it is in the cone by construction;
   `plan.make_plan` rolls out, measures the exact goal distance and runs the independent checks. A
   plan is `reached` only if that rounded rollout is within epsilon and passes every check.

The plan's `kept` says which candidate was executed ("rounded", "polished-eq10", ...), `solves` how
many solver runs the plan took (blend, relaxed, polishes, every attempt).

Modules: `options` (what to build), `program` and `blocks` (the build), `solver` (solver runs and the
program cache), `guess` (initial guesses), `rounding` (Eq. 10 and the candidate sequences), `search`
(the default pipeline); this one holds the steps and the paper's pipeline.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field, replace

import numpy as np

from drake_prepush.errors import InputError
from drake_prepush.files import quote
from drake_prepush.nlp.guess import initial_guess, sharpen_probabilities, warm_start_polish
from drake_prepush.nlp.options import VARIABLE_SETS, Options
from drake_prepush.nlp.rounding import rounded_rollout
from drake_prepush.nlp.solver import SolveError, SolverSettings, build_estimate, cached_program, run
from drake_prepush.nlp.warm import coarse_steps, set_relaxed_guess, warm_source
from drake_prepush.plan import budget_status, make_plan, plan_cost, problem
from drake_prepush.scenario import Scenario

PIPELINES = ("search", "paper")
BLEND_ITERATIONS = 30   # major iterations of the stage-1 blend (a warm start only)
NEIGHBOURS = 12         # search: polishes of sequences changed from a polished one, per relaxed solve
CONSTANT_SEQUENCES = 4  # search: single-pusher sequences among the first relaxed solve's candidates
POLISH_RESUMES = 1      # a polish stopped by the iteration limit short of the goal is resumed this many times
CONSTANT_MAJOR_ITERATIONS = 100  # SNOPT major-iteration limit of the SHORT_POLISHES (no resume)
SHORT_POLISHES = ("constant", "neighbour")   # labels polished that briefly: a single-pusher sequence, or
                                             # one warm-started from its parent's polish, either reaches
                                             # the goal in a few iterations or does not
WARM_OPTIMALITY_TOL = 1e-2   # SNOPT optimality tolerance of a relaxed solve started from a given plan (nlp.warm)
SWITCH_POLISHES = 0     # after a plan reaches the goal: polishes of sequences with fewer switches next to it
                        # (off by default: it would mask the KL term's own effect, `prepush experiment switching`)


def plan_nlp(scenario: Scenario, start=None, goal=None, *, steps: int | None = None,
             variables: str = "xi-p-P-T", solver: str = "snopt", horizon_s: float | None = None,
             polish: bool = True, restarts: int = 3, seed: int = 0, settings: SolverSettings | None = None,
             options: Options | None = None, neighbours: int = NEIGHBOURS,
             switch_polishes: int = SWITCH_POLISHES, constant_sequences: int = CONSTANT_SEQUENCES,
             pipeline: str = "search", budget_s: float | None = None, progress=None, warm_start=None,
             refine: bool = True) -> tuple[dict, dict]:
    """Plans with the entropy-relaxed NLP; returns (plan dict, info dict).

    start, goal: (3,) states (default: the scenario's problem). steps: N.
    pipeline "paper": the relaxed solve, its Eq. 10 rounding and one polish (module doc).
    pipeline "search" (default): best-first search over pusher sequences (`nlp.search`): the Eq. 10
    rounding first, then the other roundings of the relaxed solve and of the blend, up to
    `constant_sequences` single-pusher sequences (first relaxed solve only, at most
    CONSTANT_MAJOR_ITERATIONS major iterations each), up to `neighbours` sequences one segment from a
    polished one per relaxed solve, and up to `restarts` relaxed solves through waypoints
    (`restart_waypoints`, seeded by `seed`) as further roots, until a plan reaches the goal. Once one
    does, up to `switch_polishes` (default 0) sequences next to it with fewer switches are polished as
    well and the plan of lowest Eq. 6a cost (plan.plan_cost) is kept.
    warm_start: a plan dict or its segments (pusher, twist, duration_s), e.g. a re-plan's remaining plan:
    the relaxed solve starts from it (no blend) and its sequence is polished from it right after the
    Eq. 10 rounding (`nlp.warm`). refine (search pipeline, no warm_start): N >= warm.REFINE_FROM is
    planned coarse to fine, from the plan at `warm.coarse_steps(N)` (when it passes its checks).
    budget_s: wall-clock seconds (None: no limit); checked between solves, when it runs out the best
    plan found so far is returned, its status saying so. progress: None (silent) or a callable given
    a line of text about every 2 s past the first 2 s (stage, candidates tried, best d, elapsed).
    info: build and solve times, the solver statuses, the relaxed probabilities and cost terms,
    max_p (per segment), attempts, solves and which candidate was kept.
    Raises SolveError when the first relaxed solve returns no usable point.
    """
    _check_arguments(variables, pipeline, budget_s, neighbours=neighbours, switch_polishes=switch_polishes,
                     constant_sequences=constant_sequences, restarts=restarts)
    checked = problem(scenario, start, goal, steps)
    settings = replace(settings or SolverSettings(), solver=solver)
    base = options or Options()
    base = replace(base, variables=variables, num_steps=checked.steps, horizon_s=horizon_s or base.horizon_s,
                   pushers=None)
    from drake_prepush.clock import Clock
    from drake_prepush.nlp.search import search_plan

    clock = Clock(budget_s, progress)
    coarse = None
    if warm_start is not None:
        warm = warm_source(scenario, base, checked.start, warm_start, checked.steps)
    elif pipeline == "search" and polish and refine and coarse_steps(checked.steps):
        coarse = plan_nlp(scenario, checked.start, checked.goal, steps=coarse_steps(checked.steps),
                          variables=variables, solver=solver, horizon_s=horizon_s, restarts=restarts, seed=seed,
                          settings=settings, options=options, neighbours=neighbours,
                          switch_polishes=switch_polishes, constant_sequences=constant_sequences,
                          budget_s=budget_s, progress=progress, refine=False)
        if _no_time_to_refine(scenario, base, checked, coarse, clock, budget_s):
            return coarse
        warm = _refined(scenario, base, checked, *coarse)
    else:
        warm = None

    def attempt(waypoint=None) -> _Attempt:
        return _Attempt(scenario, checked.start, checked.goal, checked.steps, variables, solver, base, settings,
                        waypoint, clock=clock, warm=warm if waypoint is None else None)

    if pipeline == "paper" or not polish:
        first = attempt()
        best = _paper(first, polish)
        best, info = finish(best, [first])
    else:
        best, info = search_plan(attempt, scenario, checked, restarts=int(restarts), seed=seed,
                                 neighbours=int(neighbours), switch_polishes=int(switch_polishes),
                                 constant_sequences=int(constant_sequences))
    info["pipeline"] = best["pipeline"] = pipeline if polish else "paper"
    if coarse is not None:
        _add_coarse(best, info, *coarse)
    if clock.exhausted() and not best["reached"]:
        best["status"] = info["status"] = budget_status(best)
    return best, info


def plan_constant(scenario: Scenario, start, goal, *, steps: int, pusher: int, variables: str = "xi-p-P-T",
                  solver: str = "snopt", horizon_s: float | None = None, options: Options | None = None,
                  settings: SolverSettings | None = None, major_iterations: int = CONSTANT_MAJOR_ITERATIONS
                  ) -> dict | None:
    """One short polish (at most `major_iterations`) of the single-pusher sequence (pusher,) * steps
    from the paper's initial guess, no relaxed solve: its checked plan, or None without a finite point.
    A route's legs try it first (`nlp.route`): inside one convex piece one pusher often does."""
    checked = problem(scenario, start, goal, steps)
    base = replace(options or Options(), variables=variables, num_steps=checked.steps, pushers=None,
                   horizon_s=horizon_s or (options or Options()).horizon_s)
    settings = replace(settings or SolverSettings(), solver=solver)
    settings = replace(settings, polish_major_iterations=min(settings.polish_major_iterations, major_iterations))
    from drake_prepush.clock import Clock
    a = _Attempt(scenario, checked.start, checked.goal, checked.steps, variables, solver, base, settings, None,
                 clock=Clock(), status="no relaxed solve (single-pusher polish)")
    a.relaxed = {"p": np.eye(len(scenario.pushers))[np.full(checked.steps, int(pusher))]}
    a.info = {"polish_build_time_s": 0.0, "polish_solve_time_s": 0.0, "polish_cpu_s": 0.0}
    plan, _ = polish_sequence(a, "constant", None, (int(pusher),) * checked.steps)
    if plan is not None:
        plan["solve_time_s"], plan["solve_cpu_s"] = a.info["polish_solve_time_s"], a.info["polish_cpu_s"]
        plan["build_time_s"], plan["solves"], plan["attempts"] = a.info["polish_build_time_s"], a.solves, 0
    return plan


def _check_arguments(variables: str, pipeline: str, budget_s, **counts) -> None:
    """plan_nlp's own arguments: InputError naming the first bad one."""
    for name, value in counts.items():
        if isinstance(value, bool) or int(value) != value or value < 0:
            raise InputError(f"{name} = {quote(value)}: expected an integer >= 0")
    if variables not in VARIABLE_SETS:
        raise InputError(f"variables {quote(variables)}: expected one of {', '.join(VARIABLE_SETS)}")
    if pipeline not in PIPELINES:
        raise InputError(f"pipeline {quote(pipeline)}: expected one of {', '.join(PIPELINES)}")
    if budget_s is not None and (isinstance(budget_s, bool) or not budget_s > 0 or not np.isfinite(budget_s)):
        raise InputError(f"budget_s = {quote(budget_s)}: expected a positive number of seconds or None")


def _no_time_to_refine(scenario, base, checked, coarse: tuple, clock, budget_s) -> bool:
    """True (and the coarse plan says why) when less of the budget is left than building the N-segment
    program is estimated to take (`solver.build_estimate`; a build is not cut short: at N = 10 with
    --variables xi-p one took 26 s): the coarse plan is then the best found."""
    estimate = build_estimate(scenario, base, replace(base, num_steps=coarse_steps(checked.steps)))
    if not (clock.exhausted() or (budget_s is not None and clock.remaining() < estimate)):
        return False
    plan, info = coarse
    why = (f"{checked.steps} segments not planned: {max(clock.remaining(), 0.0):.3g} s of the budget were "
           f"left, their program's build alone was estimated at {estimate:.3g} s")
    plan["refine_skipped"] = info["refine_skipped"] = why
    if not plan["reached"]:
        plan["status"] = info["status"] = budget_status(plan, f" at {plan['num_steps']} segments ({why})")
    return True


def _refined(scenario, base, checked, plan: dict, info: dict) -> dict | None:
    """The N-segment warm start from a coarse plan that passes its checks, reaching the goal or not (its
    polished edge forces and speeds when it has them), else None."""
    if not plan["segments"] or "check_failures" in plan:
        return None     # a plan that misses still starts the finer program closer than a straight line
    solution = info.get("solution")
    lam = speed = None
    if solution is not None and solution["speed"] is not None:
        lam, speed = solution["lam"][:, 0], solution["speed"][:, 0]
    return warm_source(scenario, base, checked.start, plan, checked.steps, lam, speed)


def _add_coarse(best: dict, info: dict, plan: dict, coarse_info: dict) -> None:
    """Charges the coarse plan's solves and times to the refined plan, and records it."""
    for key, info_key in (("solve_time_s", "solve_time_s"), ("build_time_s", "build_time_s_total"),
                          ("solve_cpu_s", "solve_cpu_s"), ("solves", "solves")):
        best[key] = info[info_key] = best[key] + plan[key]
    info["total_time_s"] = best["solve_time_s"] + best["build_time_s"]
    best["coarse"] = info["coarse"] = {"steps": plan["num_steps"], "kept": plan.get("kept"),
                                       "reached": plan["reached"], "solves": plan["solves"],
                                       "goal_distance": plan["goal_distance"]}


def rank(plan):
    """Plans ordered by: reached first, passing the checks, then goal distance."""
    return (not plan["reached"], "check_failures" in plan, plan["goal_distance"])


def rank_by_cost(plan):
    """As rank, but plans that reach the goal by their Eq. 6a cost (goal distance, path, switches:
    plan.plan_cost), used with switch polishes."""
    reached = plan["reached"]
    return (not reached, "check_failures" in plan, plan_cost(plan) if reached else plan["goal_distance"])


def finish(best: dict, attempts: list, tried: int = 0) -> tuple[dict, dict]:
    """The kept plan with the times, solves and attempts of every attempt summed; (plan, info).

    info is the kept plan's attempt's (relaxed status and probabilities, ...) plus the totals."""
    owner = next((a for a in attempts if any(p is best for p in a.plans)), attempts[0])
    info = dict(owner.info)
    info["solution"] = owner.solutions.get(id(best))
    spent = {key: sum(a.info.get(key, 0.0) for a in attempts)
             for key in ("build_time_s", "relaxed_solve_time_s", "polish_build_time_s", "polish_solve_time_s",
                         "relaxed_cpu_s", "polish_cpu_s")}
    best["solve_time_s"] = info["solve_time_s"] = float(spent["relaxed_solve_time_s"] + spent["polish_solve_time_s"])
    best["build_time_s"] = info["build_time_s_total"] = float(spent["build_time_s"] + spent["polish_build_time_s"])
    best["solve_cpu_s"] = info["solve_cpu_s"] = float(spent["relaxed_cpu_s"] + spent["polish_cpu_s"])
    info["total_time_s"] = best["solve_time_s"] + best["build_time_s"]
    best["attempts"] = info["attempts"] = len(attempts)
    best["solves"] = info["solves"] = int(sum(a.solves for a in attempts))
    best["candidates"] = info["candidates"] = int(tried)
    for key in ("kept", "goal_distance", "reached"):
        info[key] = best[key]
    return best, info


@dataclass
class _Attempt:
    """One relaxed solve of `plan_nlp` (the first, or a restart through `waypoint`): its problem, the
    relaxed solution, the plans made from it, `info`, its solver runs and the shared clock."""

    scenario: Scenario
    start: np.ndarray
    goal: np.ndarray
    steps: int
    variables: str
    solver: str
    base: Options
    settings: SolverSettings
    waypoint: np.ndarray | None
    clock: object = None               # clock.Clock: the budget and the progress lines
    status: str = ""
    relaxed: dict = field(default_factory=dict)
    blend: dict | None = None          # the stage-1 blend's solution (None without it)
    info: dict = field(default_factory=dict)
    plans: list = field(default_factory=list)
    statuses: list = field(default_factory=list)   # polish statuses, in order
    solves: int = 0
    scores: np.ndarray | None = None   # (N, M) p that ranks sequences: the blend's, else the relaxed
    warm: dict | None = None           # nlp.warm.warm_source: the relaxed solve starts there (no blend)
    solutions: dict = field(default_factory=dict)   # id(plan) -> the polished solution it came from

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

    def run(self, program, settings, stage):
        """One solver run (solver.run), counted."""
        self.solves += 1
        return run(program, settings, stage)


def solve_relaxed(a: _Attempt) -> dict:
    """Stages 1 and 2 (the blend, then Eq. 14) and the Eq. 10 rounding: fills a.relaxed, a.blend,
    a.status, a.scores and a.info, appends the plainly rounded plan to a.plans and returns it."""
    scenario, base, settings = a.scenario, a.base, a.settings
    program, build_time = cached_program(scenario, base)
    program.set_problem(a.start, a.goal)
    solve_time = relaxed_cpu = 0.0
    if a.warm is not None:
        # From a given plan (a re-plan's remainder, a coarser horizon's plan): no blend, which would
        # only move it back towards the straight line between start and goal.
        set_relaxed_guess(program, a.warm, a.start, a.goal)
    else:
        initial_guess(program, a.start, a.goal, a.waypoint)
    if "entropy" in program.terms and a.warm is None:
        # Stage 1 without the entropy and KL terms: at uniform p the entropy term (lambda_e N log M)
        # outweighs the goal term by an order of magnitude, so a single solve makes p one-hot
        # first and settles on whatever pusher is nearest; the blend solved first shows which
        # pushers move the pad towards the goal, and stage 2 (the full Eq. 14) starts from it.
        weights = dataclasses.replace(scenario.weights, lambda_e=0.0, lambda_kl=0.0)
        blend, blend_build = cached_program(scenario.with_changes(weights=weights), base)
        blend.set_problem(a.start, a.goal)
        blend.prog.SetInitialGuessForAllVariables(program.prog.initial_guess())
        blend_result, blend_time, blend_cpu = a.run(blend, replace(settings, major_iterations=BLEND_ITERATIONS),
                                                    "blend")
        build_time += blend_build
        solve_time += blend_time
        relaxed_cpu += blend_cpu
        x = blend_result.get_x_val()
        if np.all(np.isfinite(x)):
            program.prog.SetInitialGuessForAllVariables(x)
            a.blend = blend.solution(blend_result)
            sharpen_probabilities(program, a.blend)
    if a.warm is not None:
        # From a given plan the relaxation only moves switches (its value is within 1e-4 of the optimum
        # long before a tolerance of 1e-3 is met at N = 30): a looser optimality tolerance.
        settings = replace(settings, optimality_tol=max(settings.optimality_tol, WARM_OPTIMALITY_TOL))
    result, stage_time, stage_cpu = a.run(program, settings, "relaxed")
    a.status = status = result.get_solution_result().name
    a.info = {"variables": a.variables, "solver": a.solver, "num_steps": a.steps, "build_time_s": build_time,
              "relaxed_solve_time_s": solve_time + stage_time, "relaxed_status": status, "polish_status": None,
              "polish_build_time_s": 0.0, "polish_solve_time_s": 0.0, "kept": "rounded",
              "relaxed_cpu_s": relaxed_cpu + stage_cpu, "polish_cpu_s": 0.0}
    a.relaxed = relaxed = program.solution(result)
    if not np.all(np.isfinite(relaxed["xi"])) or not np.all(np.isfinite(relaxed["p"])):
        raise SolveError(f"the {a.solver} solve returned no usable point (status {status})")
    a.scores = (a.blend or relaxed)["p"]   # the blend's p has not been driven one-hot
    chosen = np.argmax(relaxed["p"], axis=1)                        # Eq. 10
    a.info.update({"probabilities": relaxed["p"], "max_p": relaxed["p"].max(axis=1),
                   "relaxed_terms": relaxed["terms"], "relaxed_T_s": relaxed["T"], "chosen": chosen.tolist()})
    if a.blend is not None:
        a.info["blend_probabilities"] = a.blend["p"]
    rows = np.arange(a.steps)
    # The relaxed step was p * xi; executing xi alone (p = 1) keeps that displacement by
    # scaling the speed (exact cone) or the edge weights (polyhedral) by p.
    p_chosen = relaxed["p"][rows, chosen]
    if base.cone == "exact":
        lam_chosen, speeds = relaxed["lam"][rows, chosen], relaxed["speed"][rows, chosen] * p_chosen
    else:
        lam_chosen, speeds = relaxed["lam"][rows, chosen] * p_chosen[:, None], None
    a.plans.append(a.candidate(chosen, lam_chosen, speeds, relaxed["T"], "rounded", None))
    return a.plans[-1]


def polish_sequence(a: _Attempt, label: str, source: dict | None, sequence) -> tuple[dict | None, dict | None]:
    """Polishes one pusher sequence (p = 1); appends its plan(s) to a.plans and its status to a.statuses.

    Warm-started from `source` (a solution with (N, M) arrays: the relaxed one, the blend's, or a
    parent's polish merged into one by `search.child_source`; `warm_start_polish`) or, without one,
    from the paper's initial guess. Resumed once when stopped by the iteration limit short of the
    goal (and the budget lasts), except a single-pusher sequence ("constant": a guess that either
    reaches the goal quickly or cannot, so it also gets fewer iterations).
    Returns (its best plan, its polished solution), (None, None) without a finite point.
    """
    sequence = tuple(int(m) for m in sequence)
    info = a.info
    polisher, polish_build = cached_program(a.scenario, replace(a.base, pushers=sequence))
    polisher.set_problem(a.start, a.goal)
    if source is None:
        initial_guess(polisher, a.start, a.goal, a.waypoint)
    else:
        warm_start_polish(polisher, source, sequence, a.start, a.goal)
    constant = label in SHORT_POLISHES
    polish_settings = a.settings.for_polish()
    if constant:
        polish_settings = replace(polish_settings, major_iterations=min(
            polish_settings.major_iterations, CONSTANT_MAJOR_ITERATIONS))
    info["polish_build_time_s"] += polish_build
    best, best_solution, statuses = None, None, []
    for resume in range(1 + POLISH_RESUMES):
        result, polish_time, polish_cpu = a.run(polisher, polish_settings, "polish")
        status = result.get_solution_result().name
        statuses.append(status)
        info["polish_solve_time_s"] += polish_time
        info["polish_cpu_s"] += polish_cpu
        polished = polisher.solution(result)
        if not np.all(np.isfinite(polished["lam"])):
            break
        speeds = None if polished["speed"] is None else polished["speed"][:, 0]
        plan = a.candidate(np.array(sequence), polished["lam"][:, 0], speeds, polished["T"],
                           f"polished-{label}", status)
        a.plans.append(plan)
        a.solutions[id(plan)] = polished
        if best is None or rank(plan) < rank(best):
            best, best_solution = plan, polished
        if plan["reached"] or status != "kIterationLimit" or constant or a.clock.exhausted():
            break
        # Stopped by the iteration limit short of the goal: resume once from where it stopped.
        polisher.prog.SetInitialGuessForAllVariables(result.get_x_val())
        polish_settings = a.settings.for_polish()
    a.statuses.append("+".join(statuses))
    info["polish_status"] = "/".join(a.statuses)
    return best, best_solution


def _paper(a: _Attempt, polish: bool) -> dict:
    """The paper's pipeline: the relaxed solve, its Eq. 10 rounding and (with `polish`) one polish of it,
    warm-started from the relaxed solution; the better of the two plans."""
    rounded = solve_relaxed(a)
    if polish and not a.clock.exhausted():
        polish_sequence(a, "eq10", a.relaxed, np.argmax(a.relaxed["p"], axis=1))
        a.plans[0]["polish_status"] = a.info["polish_status"]
    return min(a.plans, key=rank) if a.plans else rounded
