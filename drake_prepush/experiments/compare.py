"""Relaxation against the exact program on seeded instances (issue 4): the rows behind `prepush compare`,
`prepush experiment exact` and scripts/bench_exact.py.

Per instance: the relaxation (`plan_nlp`: relaxed solve, argmax rounding, polish, rounded rollout), the
exact program of Eq. 6-8 by branch-and-bound (seeded with the relaxation's rounded plan) and, when SCIP
is installed (and asked for), by SCIP warm-started from the branch-and-bound incumbent. Costs are
`plan_cost` of each method's plan (Eq. 6a on its rounded rollout), so all are measured with one ruler.
"""

from __future__ import annotations

import time

import numpy as np

from drake_prepush.experiments.common import holding_starts
from drake_prepush.plan import plan_cost, switch_count
from drake_prepush.scenario import Scenario

COMPARE_THETA_RAD = 0.2   # |theta| range of sampled starts and goals (the reference's, docs/mechanics.md)
SAMPLE_BATCH = 16         # poses drawn at a time: the first k instances are the same whatever the count


def sample_instances(scenario: Scenario, count: int, seed: int,
                     theta_rad: float = COMPARE_THETA_RAD) -> list[tuple[np.ndarray, np.ndarray]]:
    """`count` seeded (start, goal) pairs: pad positions uniform in the pad region where the grasp
    holds, theta uniform in +/- theta_rad (clipped to the scenario's limit); consecutive holding
    poses of `holding_starts` make a pair."""
    limit = min(theta_rad, scenario.problem.theta_limit_rad)
    poses = holding_starts(scenario, np.random.default_rng(seed), 2 * count, theta_limit_rad=limit,
                           batch=SAMPLE_BATCH)
    return [(poses[2 * i], poses[2 * i + 1]) for i in range(count)]


def _sequence(plan: dict | None) -> str:
    if plan is None or not plan["segments"]:
        return ""
    return "-".join(str(segment["pusher"]) for segment in plan["segments"])


def _plan_columns(prefix: str, plan: dict | None) -> dict:
    if plan is None:
        return {f"{prefix}_sequence": "", f"{prefix}_cost": None, f"{prefix}_goal_distance": None,
                f"{prefix}_reached": False, f"{prefix}_check_ok": False,
                **({f"{prefix}_time_s": None} if prefix == "relaxed" else {})}
    columns = {f"{prefix}_sequence": _sequence(plan), f"{prefix}_cost": plan_cost(plan),
               f"{prefix}_goal_distance": plan["goal_distance"], f"{prefix}_reached": plan["reached"],
               f"{prefix}_check_ok": "check_failures" not in plan}
    if prefix == "relaxed":
        columns["relaxed_time_s"] = plan["solve_time_s"]
    return columns


def _relaxed_columns(scenario: Scenario, start, goal, steps: int, variables: str) -> tuple[dict | None, dict]:
    """(the relaxation's plan or None, its row columns): plan_nlp's plan, its CPU time, its error."""
    from drake_prepush.errors import PrepushError
    from drake_prepush.nlp import plan_nlp

    columns = {}
    began_cpu = time.process_time()
    try:
        relaxed, _ = plan_nlp(scenario, start, goal, steps=steps, variables=variables)
    except PrepushError as error:
        relaxed = None
        columns["relaxed_error"] = str(error)
    relaxed_cpu = time.process_time() - began_cpu
    columns.update(_plan_columns("relaxed", relaxed))
    columns["relaxed_cpu_s"] = relaxed_cpu
    return relaxed, columns


def _exact_columns(program, start, goal, relaxed, *, scip_solver: bool, scip_time_s: float,
                   bnb_budget_s: float) -> tuple[dict | None, dict]:
    """(branch-and-bound's plan or None, the row columns of branch-and-bound and, if asked, SCIP)."""
    from drake_prepush.minlp.exact import plan_from, solve_exact

    bnb = solve_exact(program, "bnb", budget_s=bnb_budget_s, warm_plans=[relaxed] if relaxed else [])
    bnb_plan = (plan_from(program, bnb.arrays, start, goal, solver=bnb.solver, status=bnb.status,
                          time_s=bnb.time_s, extra=bnb.extra) if bnb.found else None)
    row = _plan_columns("bnb", bnb_plan)
    row.update({"bnb_status": bnb.status, "bnb_time_s": bnb.time_s, "bnb_cpu_s": bnb.cpu_s,
                "bnb_nodes": bnb.extra["nodes"],
                "bnb_leaf_solves": bnb.extra["leaf_solves"], "bnb_bound": bnb.extra["bound"],
                "bnb_gap": bnb.extra["gap"]})
    if scip_solver:
        outcome = solve_exact(program, "scip", budget_s=scip_time_s, warm=bnb.result)
        scip_plan = (plan_from(program, outcome.arrays, start, goal, solver=outcome.solver,
                               status=outcome.status, time_s=outcome.time_s, extra=outcome.extra)
                     if outcome.found else None)
        row.update(_plan_columns("scip", scip_plan))
        row.update({"scip_status": outcome.status, "scip_time_s": outcome.result.time_s,
                    "scip_nodes": outcome.extra["nodes"], "scip_bound": outcome.extra["bound"],
                    "scip_gap": outcome.extra["gap"], "scip_certified": outcome.extra["certified"]})
        # How far branch-and-bound's (local) answer can be from the global optimum: its
        # objective against SCIP's global bound (same smoothed objective, SCIP's tolerances).
        bound, local = outcome.extra["bound"], bnb.extra["objective"]
        row["bnb_global_gap"] = (max(0.0, local - bound) / abs(local)
                                 if bound is not None and local is not None and local != 0 else None)
    return bnb_plan, row


def _verdict(row: dict, relaxed, bnb_plan, tolerance: float) -> None:
    """The row's exact cost (the best of branch-and-bound and SCIP) and its comparison columns."""
    exact_costs = [row[key] for key in ("bnb_cost", "scip_cost") if key in row and row[key] is not None]
    best = min(exact_costs) if exact_costs else None
    row["exact_cost"] = best
    row["exact_reached"] = exact_reached(row)
    row["within_tol"] = (row["relaxed_cost"] is not None and best is not None
                         and row["relaxed_cost"] <= (1.0 + tolerance) * best)
    row["relaxed_minus_exact"] = (None if row["relaxed_cost"] is None or best is None
                                  else row["relaxed_cost"] - best)
    row["agree"] = bool(relaxed is not None and bnb_plan is not None
                        and row["relaxed_sequence"] == row["bnb_sequence"])
    row["time_ratio"] = (row["bnb_time_s"] / row["relaxed_time_s"]
                         if row.get("relaxed_time_s") else None)
    row["cpu_ratio"] = row["bnb_cpu_s"] / row["relaxed_cpu_s"] if row["relaxed_cpu_s"] > 0 else None


def compare(scenario: Scenario, instances: int = 20, seed: int = 0, *, steps: int | None = None,
            variables: str = "xi-p-P-T", scip_solver: bool | None = None, scip_time_s: float = 60.0,
            bnb_budget_s: float = 60.0, tolerance: float = 0.01, pairs=None, progress=None) -> list[dict]:
    """Relaxation vs exact program on seeded instances; one row (dict of plain values) per instance.

    scip_solver None: SCIP when it is installed. `within_tol` is True when the relaxation's cost is at
    most (1 + tolerance) times the best exact cost; `agree` when the pusher sequences are equal.
    pairs: explicit (start, goal) pairs instead of sampled ones. progress(row) after each instance.
    """
    from drake_prepush.minlp.exact import build_exact

    steps = int(steps or scenario.problem.num_steps)
    if scip_solver is None:
        from drake_prepush.minlp import scip
        scip_solver = scip.available()
    pairs = sample_instances(scenario, instances, seed) if pairs is None else pairs
    rows = []
    for index, (start, goal) in enumerate(pairs):
        row = {"scenario": scenario.name, "instance": index, "seed": seed, "steps": steps,
               "start": [round(float(v), 6) for v in start], "goal": [round(float(v), 6) for v in goal]}
        relaxed, columns = _relaxed_columns(scenario, start, goal, steps, variables)
        row.update(columns)
        program = build_exact(scenario, start, goal, steps, variables)
        bnb_plan, columns = _exact_columns(program, start, goal, relaxed, scip_solver=scip_solver,
                                           scip_time_s=scip_time_s, bnb_budget_s=bnb_budget_s)
        row.update(columns)
        _verdict(row, relaxed, bnb_plan, tolerance)
        rows.append(row)
        if progress:
            progress(row)
    return rows


def sequence_switches(sequence: str) -> int:
    """switch_count of a row's pusher sequence as written ("0-3-3"; "" for no plan)."""
    return switch_count(sequence.split("-") if sequence else [])


def exact_reached(row: dict) -> bool:
    """Whether the exact plan, the lower-cost one of branch-and-bound's and SCIP's (row["exact_cost"]),
    reaches the goal. With the paper's weights a switch costs lambda_kl = 0.1, more than stopping a few
    centimetres short (lambda_s = 0.9 per metre), so Eq. 6a's optimum often stops short."""
    best = row.get("exact_cost")
    if best is None:
        return False
    for prefix in ("bnb", "scip"):
        if row.get(f"{prefix}_cost") is not None and row[f"{prefix}_cost"] <= best:
            return bool(row.get(f"{prefix}_reached"))
    return False


def summarise(rows: list[dict], tolerance: float = 0.01) -> dict:
    """The issue's summary: fraction of instances within tolerance, median time ratio, medians."""
    def median(values):
        values = [v for v in values if v is not None]
        return float(np.median(values)) if values else None

    count = len(rows)
    misses = [r for r in rows if not r["within_tol"] and r["relaxed_cost"] is not None]
    reaching = [r for r in rows if exact_reached(r)]
    return {
        "instances": count,
        # Eq. 6a's optimum need not reach the goal (a switch costs more than stopping short); the
        # relaxed pipeline always aims to. Where the exact plan reaches it, the two aim alike.
        "exact_reached": len(reaching),
        "within_tol_where_exact_reached": sum(1 for r in reaching if r["within_tol"]),
        "misses_exact_short": sum(1 for r in misses if not exact_reached(r)),
        # Where the relaxation misses: its rounded plan switches pushers more often than the exact
        # plan (each switch costs lambda_kl), or, with as few switches, a worse continuous optimum.
        "misses": len(misses),
        "misses_with_more_switches": sum(1 for r in misses if sequence_switches(r["relaxed_sequence"])
                                         > sequence_switches(r["bnb_sequence"])),
        "within_tol_fraction": (sum(1 for r in rows if r["within_tol"]) / count) if count else None,
        "tolerance": tolerance,
        "agree_fraction": (sum(1 for r in rows if r["agree"]) / count) if count else None,
        "median_time_ratio": median(r["time_ratio"] for r in rows),
        "median_bnb_time_s": median(r["bnb_time_s"] for r in rows),
        "median_bnb_cpu_s": median(r["bnb_cpu_s"] for r in rows),
        "median_cpu_ratio": median(r["cpu_ratio"] for r in rows),
        "median_relaxed_time_s": median(r["relaxed_time_s"] for r in rows),
        "scip_certified": sum(1 for r in rows if r.get("scip_certified")),
        "scip_run": sum(1 for r in rows if "scip_status" in r),
        "median_scip_gap": median(r.get("scip_gap") for r in rows if "scip_status" in r),
        "median_bnb_global_gap": median(r.get("bnb_global_gap") for r in rows if "scip_status" in r),
        "max_bnb_global_gap": max((r["bnb_global_gap"] for r in rows if r.get("bnb_global_gap") is not None),
                                  default=None),
        "relaxed_reached": sum(1 for r in rows if r["relaxed_reached"]),
        "bnb_reached": sum(1 for r in rows if r["bnb_reached"]),
    }
