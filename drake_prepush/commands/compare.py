"""Compare the entropy relaxation with the exact mixed-integer program on seeded instances.

For K seeded start/goal pairs (pad positions uniform in the pad region where the
grasp holds, |theta| <= 0.2 rad) it solves the relaxation (`prepush plan
--method nlp`), the exact program of Eq. 6-8 by branch-and-bound (SNOPT node
solves; LOCAL bounds; seeded with one-pusher sequences and with the
relaxation's rounded plan, a feasible point of the exact program, whose solve
time is not counted again) and, when SCIP is installed, by SCIP warm-started
from the branch-and-bound incumbent (a GLOBAL bound and gap). Every cost is Eq. 6a
evaluated on the method's rounded, checked rollout: goal distance + lambda_p *
path length + lambda_kl * pusher switches.

Writes DIR/compare_SCENARIO.csv and DIR/compare_SCENARIO.md (a table) and prints
the summary: the fraction of instances where the relaxation's rounded plan is
within 1% of the exact cost (the best of branch-and-bound and SCIP), how many
of the misses switch pushers more often than the exact plan, and the median
time ratio: branch-and-bound wall time / the relaxation's solve time (relaxed
solve, polish, restarts), and the same in process CPU time, which a loaded
machine distorts less. With SCIP: how many instances it certified, its
global gap, and branch-and-bound's objective against SCIP's global bound (to
SCIP's feasibility tolerance, 1e-6).

  prepush compare --scenario square --instances 20 --seed 1 --out results/
  prepush compare --scenario t_shape --instances 5 --no-scip

Exit codes: 0 done; 2 bad input.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from drake_prepush.commands.options import (
    MAX_BUDGET_S, MAX_INSTANCES, parse_steps, quote, require_count, require_seed)
from drake_prepush.errors import InputError

COLUMNS = [
    "instance", "start", "goal",
    "relaxed_sequence", "relaxed_cost", "relaxed_goal_distance", "relaxed_reached", "relaxed_time_s",
    "bnb_sequence", "bnb_cost", "bnb_goal_distance", "bnb_reached", "bnb_status", "bnb_time_s", "bnb_cpu_s",
    "bnb_nodes",
    "bnb_leaf_solves", "bnb_bound", "bnb_gap",
    "scip_sequence", "scip_cost", "scip_goal_distance", "scip_reached", "scip_status", "scip_time_s",
    "scip_nodes", "scip_bound", "scip_gap", "scip_certified", "bnb_global_gap",
    "exact_cost", "exact_reached", "relaxed_minus_exact", "within_tol", "agree", "time_ratio", "relaxed_cpu_s", "cpu_ratio",
    "relaxed_error",
]


def add_arguments(parser) -> None:
    parser.add_argument("--scenario", default="square", help="bundled scenario name or YAML path (default: square)")
    parser.add_argument("--instances", type=int, default=20, help="number K of seeded start/goal pairs (default 20)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the instance sampler (default 0)")
    parser.add_argument("--steps", type=int, help="push segments N (default: the scenario's)")
    parser.add_argument("--out", default=".", metavar="DIR", help="folder for the CSV and the table (default .)")
    parser.add_argument("--no-scip", action="store_true", help="skip SCIP even when it is installed")
    parser.add_argument("--scip-time", type=float, default=60.0, help="SCIP time limit per instance in s (default 60)")
    parser.add_argument("--bnb-time", type=float, default=60.0,
                        help="branch-and-bound time limit per instance in s (default 60)")


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.6g}" if math.isfinite(value) else ""
    if isinstance(value, list):
        return json.dumps(value)
    return str(value)


TABLE = [("#", "instance"), ("relaxed seq", "relaxed_sequence"), ("relaxed cost", "relaxed_cost"),
         ("relaxed d", "relaxed_goal_distance"), ("B&B seq", "bnb_sequence"), ("B&B cost", "bnb_cost"),
         ("B&B d", "bnb_goal_distance"), ("SCIP cost", "scip_cost"), ("SCIP bound", "scip_bound"),
         ("SCIP gap", "scip_gap"), ("B&B vs SCIP bound", "bnb_global_gap"), ("agree", "agree"), ("within 1%", "within_tol"),
         ("relaxed s", "relaxed_time_s"), ("B&B s", "bnb_time_s"), ("B&B nodes", "bnb_nodes"),
         ("SCIP s", "scip_time_s")]


def summary_lines(summary: dict) -> list[str]:
    def pct(value):
        return "n/a" if value is None else f"{100 * value:.0f}%"

    def num(value, unit=""):
        return "n/a" if value is None else f"{value:.3g}{unit}"

    lines = [
        f"relaxation within {100 * summary['tolerance']:.0f}% of the exact cost: {pct(summary['within_tol_fraction'])} "
        f"of {summary['instances']} instances (same pusher sequence: {pct(summary['agree_fraction'])}); "
        f"of the {summary['misses']} misses, {summary['misses_with_more_switches']} switch pushers more often "
        f"than the exact plan",
        f"median time ratio (branch-and-bound / relaxation): {num(summary['median_time_ratio'])}; "
        f"median times: relaxation {num(summary['median_relaxed_time_s'], ' s')}, "
        f"branch-and-bound {num(summary['median_bnb_time_s'], ' s')} (local bounds); CPU: branch-and-bound "
        f"{num(summary['median_bnb_cpu_s'], ' s')}, ratio {num(summary['median_cpu_ratio'])}",
        f"goal reached (<= epsilon): relaxation {summary['relaxed_reached']}, "
        f"branch-and-bound {summary['bnb_reached']} of {summary['instances']}",
        f"where the exact plan reaches the goal ({summary['exact_reached']} instances) the relaxation is within "
        f"{100 * summary['tolerance']:.0f}% on {summary['within_tol_where_exact_reached']}; in "
        f"{summary['misses_exact_short']} of the {summary['misses']} misses the exact optimum stops short of the "
        f"goal rather than switch pushers (Eq. 6a: a switch costs lambda_kl)",
    ]
    if summary["scip_run"]:
        gap = summary["median_scip_gap"]
        lines.append(f"SCIP: certified global optimum on {summary['scip_certified']} of {summary['scip_run']} "
                     f"instances; median global gap {'n/a' if gap is None else f'{100 * gap:.2g}%'}")
        local, worst = summary["median_bnb_global_gap"], summary["max_bnb_global_gap"]
        lines.append("branch-and-bound objective vs SCIP's global bound: median gap "
                     f"{'n/a' if local is None else f'{100 * local:.2g}%'}, worst "
                     f"{'n/a' if worst is None else f'{100 * worst:.2g}%'} (SCIP feasibility tolerance 1e-6)")
    else:
        from drake_prepush.minlp import scip
        reason = ("--no-scip" if scip.available()
                  else "install drake_prepush[exact] for a global bound")
        lines.append(f"SCIP: not run ({reason})")
    return lines


def write_table(rows: list[dict], summary: dict, scenario_name: str, path: Path) -> None:
    from drake_prepush import files
    header = "| " + " | ".join(title for title, _ in TABLE) + " |"
    rule = "|" + "|".join("---" for _ in TABLE) + "|"
    body = ["| " + " | ".join(_cell(row.get(key)) for _, key in TABLE) + " |" for row in rows]
    text = [f"# Relaxation vs exact program: {scenario_name}", "",
            "Costs are Eq. 6a on each method's rounded rollout; d is the rounded goal distance. "
            "Branch-and-bound bounds are local (non-convex node problems); SCIP's are global.", "",
            header, rule, *body, "", *[f"- {line}" for line in summary_lines(summary)], ""]
    files.write_atomic(path, "\n".join(text), "--out")


def run(args) -> int:
    from drake_prepush import files
    from drake_prepush.experiments import common, compare
    from drake_prepush.minlp import scip
    from drake_prepush.scenario import load_scenario

    require_count(args.instances, "--instances", 1, MAX_INSTANCES)
    parse_steps(args.steps)
    require_seed(args.seed)
    for name, value in (("--scip-time", args.scip_time), ("--bnb-time", args.bnb_time)):
        if not (math.isfinite(value) and 0 < value <= MAX_BUDGET_S):
            raise InputError(f"{name} {quote(value)}: expected a positive number of seconds, "
                             f"at most {MAX_BUDGET_S:g}")
    scenario = load_scenario(args.scenario)
    use_scip = scip.available() and not args.no_scip
    out = files.check_folder(args.out, "--out")

    def progress(row):
        scip_text = (f", SCIP {row.get('scip_status')} gap {_cell(row.get('scip_gap'))}"
                     if "scip_status" in row else "")
        print(f"instance {row['instance']}: relaxed {row['relaxed_sequence'] or '-'} cost {_cell(row['relaxed_cost'])}"
              f" ({_cell(row['relaxed_time_s'])} s); B&B {row['bnb_sequence'] or '-'} cost {_cell(row['bnb_cost'])}"
              f" ({row['bnb_time_s']:.3g} s, {row['bnb_nodes']} nodes){scip_text}", flush=True)

    rows = compare.compare(scenario, args.instances, args.seed, steps=args.steps, scip_solver=use_scip,
                         scip_time_s=args.scip_time, bnb_budget_s=args.bnb_time, progress=progress)
    summary = compare.summarise(rows)
    csv_path = out / f"compare_{scenario.name}.csv"
    table_path = out / f"compare_{scenario.name}.md"
    common.write_csv(csv_path, rows, columns=COLUMNS, cell=_cell)
    write_table(rows, summary, scenario.name, table_path)
    for line in summary_lines(summary):
        print(line)
    print(f"wrote {csv_path} and {table_path}")
    return 0
