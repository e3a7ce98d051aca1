"""Speed of the NLP planner: the protocols of scripts/bench_nlp.py and scripts/profile_nlp.py.

`bench` (one object, N and variable set; scripts/bench_nlp.py runs each bundled object): seeded start
states drawn uniformly from the pad region (geometry.sample_poses) among those where the
grasp holds the object against gravity (elsewhere, e.g. the T's stem tip, no
stable push exists and no plan can start), the scenario's default
goal, the paper's weights and epsilon = 1e-4. Prints per object, N and
variable set: median and worst solve time (wall clock, relaxed solve + polish,
every restart included; the one-off program build is reported apart, and the
median CPU time too, which a shared machine disturbs less), the fraction
of plans reached (rounded rollout within epsilon and every check passing), the
median rounded goal distance, the median over segments and instances of
max_m p_n^m at the relaxed solution, the mean number of attempts (restarts
through waypoints while not reached) and the fraction reached on the first
attempt by the paper's rounding alone (argmax p, Eq. 10, then the polish),
without the fallback roundings.

`profile` (one object and N), where the planner's time goes (solves per plan, SNOPT function evaluations
and their cost): plans from seeded starts (`sample_starts`) to the object's
goal twice: a first pass builds every program the plans need (one per
scenario, N and pusher sequence; `nlp.cached_program`), then every cached
program gets a zero cost that counts the solver's function evaluations (its
value and gradient are 0, so the iterates are unchanged; it adds one Python
call to each evaluation, which the solver's share below includes), and the
second pass is measured
through `nlp.nlp_solver.SOLVE_LOG`. Per stage (blend = stage 1, relaxed = stage 2,
polish) it prints the solves per plan, the median wall time of a solve, the
median number of evaluations, the median wall time per evaluation, what evaluating
all of the program's nonlinear costs and constraints once costs (Drake's C++
Eval with AutoDiffXd, called from Python, the per-call Python overhead of a
trivial constraint subtracted), and the rest (median over solves): the share
of a solve spent in the solver itself (SNOPT's QP subproblems, factorisations, line search) and
Drake's wrapper. The T's and L's containment is a Python evaluator, which an Eval
from Python converts twice (into C++ and back into Python): for them the
evaluation cost is an upper bound and the solver's share a lower bound (shown
as 0 % when the bound is negative).
"""

from __future__ import annotations

import time
from collections import defaultdict

import numpy as np
from pydrake.autodiffutils import InitializeAutoDiff
from pydrake.solvers import MathematicalProgram

from drake_prepush import nlp
from drake_prepush.experiments import common
from drake_prepush.nlp import solver as nlp_solver
from drake_prepush.scenario import load_scenario


def sample_starts(scenario, count: int, seed: int) -> np.ndarray:
    """`count` seeded holding starts (common.holding_starts, drawn 4 * count + 20 at a time as this
    benchmark always has, so its starts stay those of earlier runs)."""
    return common.holding_starts(scenario, seed, count, batch=4 * count + 20)


def bench(name: str, steps: int, variables: str, starts: int, seed: int, solver: str,
          region: str = "cover", random_goals: bool = False) -> dict:
    """One row of scripts/bench_nlp.py: plans from `starts` seeded starts (and goals) of one object (module doc)."""
    scenario = load_scenario(name)
    poses = sample_starts(scenario, starts, seed)
    goals = sample_starts(scenario, starts, seed + 1) if random_goals else [scenario.problem.goal] * len(poses)
    times, cpus, builds, distances, reached, max_p, attempts, failures = [], [], [], [], [], [], [], 0
    eq10 = []
    for start, goal in zip(poses, goals):
        try:
            plan, info = nlp.plan_nlp(scenario, start, goal, steps=steps, variables=variables, solver=solver,
                                        options=nlp.Options(region=region))
        except nlp.SolveError:
            failures += 1
            continue
        times.append(plan["solve_time_s"])
        cpus.append(plan["solve_cpu_s"])
        builds.append(plan["build_time_s"])
        distances.append(plan["goal_distance"])
        reached.append(plan["reached"])
        max_p.extend(np.max(info["probabilities"], axis=1).tolist())
        attempts.append(info["attempts"])
        # Reached on the first attempt with the paper's rounding (argmax p, Eq. 10, then polish).
        eq10.append(plan["reached"] and info["attempts"] == 1 and plan["kept"] in ("rounded", "polished-eq10"))
    return {"object": name, "N": steps, "variables": variables, "instances": starts,
            "median_s": float(np.median(times)) if times else float("nan"),
            "worst_s": float(np.max(times)) if times else float("nan"),
            "median_cpu_s": float(np.median(cpus)) if cpus else float("nan"),
            "build_s": float(np.max(builds)) if builds else float("nan"),
            "reached": float(np.sum(reached)) / starts,
            "median_d": float(np.median(distances)) if distances else float("nan"),
            "median_max_p": float(np.median(max_p)) if max_p else float("nan"),
            "mean_attempts": float(np.mean(attempts)) if attempts else float("nan"),
            "eq10": float(np.sum(eq10)) / starts,
            "failed_solves": failures}


_LINEAR = ("LinearConstraint", "LinearEqualityConstraint", "BoundingBoxConstraint", "LinearCost")
STAGES = ("blend", "relaxed", "polish")


class _Counter:
    """A zero cost that counts its evaluations."""

    calls = 0

    def __call__(self, x):
        _Counter.calls += 1
        return x[0] * 0.0


class _Log(list):
    """nlp_solver.SOLVE_LOG that stamps each record with the evaluations counted during its solve."""

    def __init__(self):
        super().__init__()
        self.mark = 0

    def append(self, record):
        record["evaluations"] = _Counter.calls - self.mark
        self.mark = _Counter.calls
        super().append(record)


def _eval_time(bindings, repeats: int = 50) -> float:
    """Seconds to evaluate every binding once with AutoDiffXd (at a random point within 0.1 % of the guess):
    per binding the fastest of 5 batches of `repeats` calls, the least disturbed by other jobs."""
    rng = np.random.default_rng(0)
    total = 0.0
    for binding, x in bindings:
        evaluator = binding.evaluator()
        point = InitializeAutoDiff(x * (1.0 + 1e-3 * rng.standard_normal(x.shape)))   # keeps signs (log p)
        evaluator.Eval(point)
        batches = []
        for _ in range(5):
            began = time.perf_counter()
            for _ in range(repeats):
                evaluator.Eval(point)
            batches.append((time.perf_counter() - began) / repeats)
        total += min(batches)
    return total


def call_overhead() -> float:
    """Seconds a trivial symbolic constraint takes per Eval called from Python (subtracted)."""
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(2)
    binding = prog.AddConstraint(x[0] * x[1] + x[0] * x[0] * x[1], -1.0, 1.0)
    return _eval_time([(binding, np.array([0.3, 0.4]))], repeats=400)


def evaluation_cost(program, overhead: float) -> float:
    """Seconds per evaluation of the program's nonlinear costs and constraints (no linear ones: SNOPT
    holds those as a constant matrix)."""
    prog = program.prog
    guess = prog.initial_guess()
    bindings = []
    for binding in list(prog.GetAllConstraints()) + list(prog.GetAllCosts()):
        if type(binding.evaluator()).__name__ in _LINEAR:
            continue
        x = np.array([guess[prog.FindDecisionVariableIndex(v)] for v in binding.variables()])
        bindings.append((binding, x))
    return max(_eval_time(bindings) - overhead * len(bindings), 0.0)


def _stage(program) -> str:
    """Which stage of plan_nlp solves this cached program: the blend is the relaxation without the
    entropy and KL terms (relax._solve_relaxed), a polish has one pusher per segment."""
    if program.options.pushers is not None:
        return "polish"
    weights = program.scenario.weights
    return "blend" if weights.lambda_e == 0 and weights.lambda_kl == 0 else "relaxed"


def profile(name: str, steps: int, starts: int, seed: int, overhead: float) -> None:
    """Plans from `starts` seeded starts to the object's goal twice and prints the table per stage (module doc)."""
    scenario = load_scenario(name)
    poses = sample_starts(scenario, starts, seed)
    goal = scenario.problem.goal
    nlp.clear_cache()
    for start in poses:                       # first pass: builds every program the plans use
        nlp.plan_nlp(scenario, start, goal, steps=steps)
    per_eval = defaultdict(list)              # per stage, measured before the counters are added
    for program in nlp.cached_programs():
        per_eval[_stage(program)].append(evaluation_cost(program, overhead))
    counter = _Counter()
    for program in nlp.cached_programs():
        program.prog.AddCost(counter, vars=[program.prog.decision_variables()[0]])
    log = nlp_solver.SOLVE_LOG = _Log()
    plans = []
    try:
        for start in poses:
            began = time.perf_counter()
            plan, _ = nlp.plan_nlp(scenario, start, goal, steps=steps)
            plans.append((time.perf_counter() - began, plan["solve_time_s"], plan["reached"]))
    finally:
        nlp_solver.SOLVE_LOG = None
    by_stage = defaultdict(list)
    for record in log:
        by_stage[record["stage"]].append(record)
    solve_times = [p[1] for p in plans]
    print(f"\n{name}, N = {steps}: {len(plans)} plans, {sum(p[2] for p in plans)} reached; median solve time "
          f"{np.median(solve_times) * 1e3:.1f} ms (all solves of a plan), median plan wall time "
          f"{np.median([p[0] for p in plans]) * 1e3:.1f} ms (with the rollout and checks)")
    print(f"  {'stage':8} {'vars':>5} {'solves/plan':>11} {'median ms':>9} {'evals':>6} {'us/eval':>8} "
          f"{'eval us':>8} {'solver share':>12}")
    for stage in STAGES:
        records = by_stage.get(stage, [])
        if not records:
            continue
        wall = np.array([r["wall_s"] for r in records])
        evals = np.array([max(r["evaluations"], 1) for r in records])
        cost = float(np.median(per_eval.get(stage) or [np.nan]))
        share = max(float(np.median(1.0 - evals * cost / wall)), 0.0)
        print(f"  {stage:8} {int(np.median([r['variables'] for r in records])):>5} {len(records) / len(plans):>11.2f} "
              f"{np.median(wall) * 1e3:>9.1f} {int(np.median(evals)):>6} {np.median(wall / evals) * 1e6:>8.0f} "
              f"{cost * 1e6:>8.0f} {share * 100:>11.0f}%")
