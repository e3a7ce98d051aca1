"""Benchmark RRT-MC: goal distance after 1, 10 and 60 s, beside the NLP, on the same instances.

For each numerical-study object (square, t_shape, l_shape) the start states are
drawn with geometry.sample_poses(scenario.pad_region, np.random.default_rng(SEED),
STARTS, theta_limit), the goal is the scenario's default goal, and the NLP
benchmark uses the same instances. Each instance gets ONE RRT-MC run of the
longest budget (RRT seed = SEED + instance index); the goal distance after the
shorter budgets is read off that run's anytime history. For a given seed the
samples and accepted nodes come in a fixed order, so a shorter run would have
stopped on the same tree, up to wall-time jitter. Starts where the grasp cannot
hold the object (part of the T's stem) are reported and skipped.

If drake_prepush.nlp.relax.plan_nlp is importable, the NLP's rounded goal distance
on the same instance is printed beside it (use --no-nlp to skip).

Distances are the paper's d = 0.9 ||dxz|| + 0.1 |dtheta| (m-weighted). Wall-time
budgets depend on the machine and on its load; the script prints the node and
iteration counts so runs on different machines can be compared.

Usage:
  python scripts/bench_rrt.py                 # full: 3 objects x 20 starts x one 60 s run (~60 min)
  python scripts/bench_rrt.py --quick         # 3 starts per object, budgets 0.5 and 2 s
  python scripts/bench_rrt.py --objects square --starts 5 --checkpoints 1,10 --json out.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from drake_prepush import mechanics
from drake_prepush.errors import PrepushError
from drake_prepush.geometry import sample_poses
from drake_prepush.plan import check_plan
from drake_prepush.rrt import DEFAULT_STEP_M, plan_rrt
from drake_prepush.scenario import load_scenario

OBJECTS = ("square", "t_shape", "l_shape")


def load_nlp():
    """drake_prepush.nlp.relax.plan_nlp, or None when the NLP is not available."""
    try:
        from drake_prepush.nlp import plan_nlp
    except ImportError:
        return None
    return plan_nlp


def best_at(history, elapsed_s: float) -> float:
    """Best goal distance after `elapsed_s` s, from [elapsed_s, best, nodes, iterations] rows."""
    best = history[0][1]
    for row in history:
        if row[0] > elapsed_s:
            break
        best = row[1]
    return best


def instances(scenario, count: int, seed: int) -> np.ndarray:
    limit = scenario.problem.theta_limit_rad
    return sample_poses(scenario.pad_region, np.random.default_rng(seed), count, limit)


def run_nlp(plan_nlp, scenario, start, goal) -> dict:
    began = time.perf_counter()
    try:
        result = plan_nlp(scenario, start, goal)
    except PrepushError as error:
        return {"nlp_error": str(error), "nlp_time_s": time.perf_counter() - began}
    plan = result[0] if isinstance(result, tuple) else result
    return {"nlp_distance": plan["goal_distance"], "nlp_reached": plan["reached"],
            "nlp_check_ok": check_plan(plan).ok, "nlp_time_s": time.perf_counter() - began}


def bench_object(name: str, args, plan_nlp) -> list[dict]:
    scenario = load_scenario(name)
    goal = scenario.problem.goal
    rows = []
    for index, start in enumerate(instances(scenario, args.starts, args.seed)):
        row = {"object": name, "instance": index, "start": start.tolist(),
               "start_distance": scenario.goal_distance(start)}
        if not mechanics.grasp_margin(scenario, start[:2]) > 0:
            row["skipped"] = "the grasp cannot hold the object at this start"
            rows.append(row)
            print(f"  {name} #{index:2d}: skipped ({row['skipped']})", flush=True)
            continue
        plan = plan_rrt(scenario, start, goal, budget_s=max(args.checkpoints), step=args.step,
                        goal_bias=args.goal_bias, seed=args.seed + index)
        history = plan["best_distance_history"]
        row.update({
            "rrt": {f"{t:g}": best_at(history, t) for t in args.checkpoints},
            "rrt_distance": plan["goal_distance"], "rrt_reached": plan["reached"],
            "rrt_check_ok": check_plan(plan).ok, "rrt_segments": len(plan["segments"]),
            "nodes": plan["nodes"], "iterations": plan["iterations"],
        })
        if plan_nlp is not None:
            row.update(run_nlp(plan_nlp, scenario, start, goal))
        rows.append(row)
        print("  " + format_row(row, args.checkpoints), flush=True)
    return rows


def format_row(row: dict, checkpoints) -> str:
    rrt = "  ".join(f"{row['rrt'][f'{t:g}']:9.2e}" for t in checkpoints)
    text = (f"{row['object']:8s} #{row['instance']:2d}  d0 {row['start_distance']:8.2e}  RRT {rrt}  "
            f"nodes {row['nodes']:6d}  iters {row['iterations']:7d}  check {'ok' if row['rrt_check_ok'] else 'FAIL'}")
    if "nlp_distance" in row:
        text += (f"  | NLP {row['nlp_distance']:9.2e} {'reached' if row['nlp_reached'] else '       '} "
                 f"{row['nlp_time_s']:6.1f} s")
    elif "nlp_error" in row:
        text += f"  | NLP error: {row['nlp_error']}"
    return text


def summary(rows: list[dict], checkpoints, epsilon_of) -> list[str]:
    lines = []
    header = "  ".join(f"median@{t:g}s  reached@{t:g}s" for t in checkpoints)
    lines.append(f"{'object':8s} {'runs':>4s}  {header}  | NLP median  reached")
    for name in dict.fromkeys(r["object"] for r in rows):
        done = [r for r in rows if r["object"] == name and "rrt" in r]
        if not done:
            lines.append(f"{name:8s} {0:4d}  (no runnable instance)")
            continue
        eps = epsilon_of[name]
        cells = []
        for t in checkpoints:
            values = np.array([r["rrt"][f"{t:g}"] for r in done])
            cells.append(f"{np.median(values):11.2e}  {int(np.sum(values <= eps)):5d}/{len(done):<4d}")
        nlp = [r for r in done if "nlp_distance" in r]
        nlp_text = (f"{np.median([r['nlp_distance'] for r in nlp]):10.2e}  "
                    f"{sum(r['nlp_reached'] for r in nlp)}/{len(nlp)}" if nlp else "   n/a")
        errors = sum("nlp_error" in r for r in done)
        if errors:
            nlp_text += f" ({errors} NLP errors)"
        skipped = sum("skipped" in r for r in rows if r["object"] == name)
        lines.append(f"{name:8s} {len(done):4d}  {'  '.join(cells)}  | {nlp_text}"
                     + (f"   ({skipped} starts skipped)" if skipped else ""))
    return lines


def parse_args(argv):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="3 starts per object, checkpoints 0.5,2 s")
    parser.add_argument("--objects", default=",".join(OBJECTS), help="comma-separated scenario names")
    parser.add_argument("--starts", type=int, default=20, help="start states per object (default 20)")
    parser.add_argument("--checkpoints", default="1,10,60",
                        help="budgets in s at which to read the best distance (default 1,10,60)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the start states and the RRT (default 0)")
    parser.add_argument("--step", type=float, default=DEFAULT_STEP_M,
                        help=f"RRT step, m (default {DEFAULT_STEP_M}, as prepush plan; the reference used 0.01)")
    parser.add_argument("--goal-bias", type=float, default=0.1, help="RRT goal bias (default 0.1)")
    parser.add_argument("--no-nlp", action="store_true", help="skip the NLP column")
    parser.add_argument("--json", metavar="FILE", help="also write every row as JSON")
    args = parser.parse_args(argv)
    if args.quick:
        args.starts, args.checkpoints = 3, "0.5,2"
    try:
        args.checkpoints = sorted(float(t) for t in args.checkpoints.split(","))
    except ValueError:
        parser.error(f"--checkpoints {args.checkpoints!r}: expected comma-separated seconds")
    if not args.checkpoints or min(args.checkpoints) <= 0 or args.starts < 1:
        parser.error("--checkpoints must be positive seconds and --starts at least 1")
    args.objects = [o.strip() for o in args.objects.split(",") if o.strip()]
    return args


def main(argv=None) -> int:
    args = parse_args(argv)
    plan_nlp = None if args.no_nlp else load_nlp()
    print(f"RRT-MC benchmark: objects {', '.join(args.objects)}; {args.starts} starts each (seed {args.seed}); "
          f"one {max(args.checkpoints):g} s run per instance, read at {', '.join(f'{t:g}' for t in args.checkpoints)} s; "
          f"step {args.step} m, goal bias {args.goal_bias}; NLP: {'yes' if plan_nlp else 'no'}", flush=True)
    rows, epsilon_of = [], {}
    began = time.perf_counter()
    for name in args.objects:
        epsilon_of[name] = load_scenario(name).problem.epsilon
        rows.extend(bench_object(name, args, plan_nlp))
    print()
    for line in summary(rows, args.checkpoints, epsilon_of):
        print(line)
    print(f"(total wall time {time.perf_counter() - began:.0f} s)")
    if args.json:
        with open(args.json, "w") as stream:
            json.dump({"arguments": {k: v for k, v in vars(args).items()}, "rows": rows}, stream, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
