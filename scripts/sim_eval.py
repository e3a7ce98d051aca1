"""Simulation evaluation (issue 6, item 6): plan seeded start/goal pairs, execute them on the Panda.

For each Table II object (sim_square, sim_t_shape, sim_l_shape) it draws --pairs start/goal pairs
(geometry.sample_poses on the pad region, |theta| <= --theta-limit, seeded), plans each with the NLP
(drake_prepush.nlp.relax.plan_nlp, with --force-margin on the executed pusher's edge forces and the
paper's cone as a fallback when that plan misses the goal: experiments.simulation.plan_pair) and,
when drake_prepush.rrt exists, with RRT-MC, simulates every plan (drake_prepush.systems, 1 ms step,
no Meshcat) and prints per object and method:

  planned   plans whose rounded rollout reached the goal (the planner's own verdict)
  s@5e-4    simulations ending with d(final, goal) <= 5e-4 (strict), d = 0.9 ||dxz|| + 0.1 |dtheta|
  s@6e-3    the same at 6e-3 (standard)
  med d     median final goal distance of the simulations
  med track median d(final, the plan's own final state): the executor's error alone
  rel@5e-4  as s@5e-4, measured after the retract instead (adds the grasp's creep, see simulate)
  rtf       median real-time factor of the simulations (sim time / wall time)

Rows for every run go to --out (JSON). Runs one simulation at a time. With --pads spheres,hydroelastic
each plan is simulated with both pad contact models, one after the other, so their real-time factors
are compared side by side under the same load.

Examples:
  python scripts/sim_eval.py                       # 5 pairs per object, NLP and RRT-MC
  python scripts/sim_eval.py --pairs 2 --methods nlp --objects sim_square
  python scripts/sim_eval.py --methods nlp --pads spheres,hydroelastic
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import time

import numpy as np

from drake_prepush.errors import PrepushError
from drake_prepush.experiments.simulation import FORCE_MARGIN, execute, pairs, plan_pair
from drake_prepush.scenario import load_scenario

OBJECTS = ("sim_square", "sim_t_shape", "sim_l_shape")
PAD_MODELS = ("spheres", "hydroelastic")


def simulate(plan_dict: dict, mode: str, pads: str = "spheres") -> dict:
    from drake_prepush.plan import segments_leaving_region

    plan, result, tracking = execute(plan_dict, "<sim_eval>", mode, pads)
    return {"segments_leaving_object": segments_leaving_region(plan.scenario, plan.states),
            "final_state": result.final_state, "goal_distance": result.goal_distance,
            "released_goal_distance": result.released_goal_distance,
            "tracking_distance": tracking, "failure": result.failure, "sim_time_s": result.sim_time_s,
            "wall_time_s": result.wall_time_s, "realtime_factor": result.realtime_factor, "finish": result.finish,
            "segments": [vars(s) for s in result.segments]}


def summarise(rows: list) -> str:
    header = (f"{'object':<12} {'method':<6} {'pads':<12} {'runs':>4} {'planned':>7} {'s@5e-4':>7} {'s@6e-3':>7} "
              f"{'med d':>9} {'med track':>9} {'rel@5e-4':>8} {'rtf':>5}")
    lines = [header, "-" * len(header)]
    order = {name: i for i, name in enumerate(OBJECTS)}
    keys = sorted({(r["object"], r["method"], r.get("pads", "spheres")) for r in rows},
                  key=lambda k: (order.get(k[0], len(order)), k[0], k[1], k[2]))
    for name, method, model in keys:
        group = [r for r in rows if r["object"] == name and r["method"] == method
                 and r.get("pads", "spheres") == model]
        simulated = [r for r in group if "sim" in r]
        d = np.array([r["sim"]["goal_distance"] for r in simulated], float)
        d = np.where(np.isfinite(d), d, np.inf)          # a diverged run counts as a failure
        track = np.array([r["sim"]["tracking_distance"] for r in simulated], float)
        rtf = [r["sim"]["realtime_factor"] for r in simulated]
        released = np.array([r["sim"]["released_goal_distance"] for r in simulated], float)
        count = len(group)
        lines.append(
            f"{name:<12} {method:<6} {model:<12} {count:>4} {sum(r.get('reached', False) for r in group):>4}/{count:<2} "
            f"{int((d <= 5e-4).sum()):>4}/{count:<2} {int((d <= 6e-3).sum()):>4}/{count:<2} "
            f"{np.median(d) if len(d) else float('nan'):>9.2e} "
            f"{np.nanmedian(track) if len(track) else float('nan'):>9.2e} "
            f"{int((released <= 5e-4).sum()):>5}/{count:<2} "
            f"{np.median(rtf) if rtf else float('nan'):>5.2f}")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--pairs", type=int, default=5, help="start/goal pairs per object (default 5)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--objects", default=",".join(OBJECTS), help="comma-separated scenario names")
    parser.add_argument("--methods", default="nlp,rrt", help="nlp and/or rrt (rrt only if drake_prepush.rrt exists)")
    parser.add_argument("--theta-limit", type=float, default=0.2, help="|theta| bound of the samples, rad (default 0.2)")
    parser.add_argument("--min-separation", type=float, default=0.01, help="start-goal pad distance, m (default 0.01)")
    parser.add_argument("--rrt-budget", type=float, default=10.0, help="RRT-MC time budget per plan, s (default 10)")
    parser.add_argument("--force-margin", type=float, default=FORCE_MARGIN,
                        help="NLP: least fraction of the total pusher force on each friction-cone edge, "
                        f"in [0, 0.25) (default {FORCE_MARGIN:g}; 0: the paper's cone)")
    parser.add_argument("--mode", choices=("closed", "open"), default="closed", help="executor mode")
    parser.add_argument("--pads", default="spheres",
                        help="pad contact model(s) of the station, comma-separated: spheres (default) and/or "
                             "hydroelastic; with both, each plan runs on both, one after the other")
    parser.add_argument("--out", default="sim_eval.json", help="per-run rows (default sim_eval.json)")
    args = parser.parse_args(argv)

    methods = [m for m in args.methods.split(",") if m]
    pad_models = [m for m in args.pads.split(",") if m]
    for model in pad_models:
        if model not in PAD_MODELS:
            parser.error(f"--pads {model!r}: expected {' and/or '.join(PAD_MODELS)}, comma-separated")
    if not 0.0 <= args.force_margin < 0.25:
        parser.error(f"--force-margin {args.force_margin!r}: expected a fraction in [0, 0.25)")
    if "rrt" in methods and importlib.util.find_spec("drake_prepush.rrt") is None:
        print("drake_prepush.rrt is not available: NLP only")
        methods.remove("rrt")
    rows = []
    began = time.perf_counter()
    for name in args.objects.split(","):
        scenario = load_scenario(name)
        for index, (start, goal) in enumerate(pairs(scenario, args.pairs, args.seed, args.theta_limit,
                                                    args.min_separation)):
            for method in methods:
                row = {"object": name, "method": method, "pair": index, "start": start.tolist(),
                       "goal": goal.tolist()}
                try:
                    plan = plan_pair(method, scenario, start, goal, args.seed + index, args.rrt_budget,
                                     args.force_margin)
                except PrepushError as error:
                    row["plan_error"] = str(error)
                    rows.extend(dict(row, pads=model) for model in pad_models)
                    print(f"{name} #{index} {method}: no plan ({error})", flush=True)
                    continue
                row.update(reached=bool(plan["reached"]), planned_distance=plan["goal_distance"],
                           segments=len(plan["segments"]), force_margin=plan.get("force_margin"))
                # The same plan on every pad model, one after the other: their real-time factors
                # are measured side by side, under the same load.
                for model in pad_models:
                    run = dict(row, pads=model)
                    if plan["segments"]:
                        run["sim"] = simulate(plan, args.mode, model)
                        sim = run["sim"]
                        margin = "" if plan.get("force_margin") is None else f", margin {plan['force_margin']:g}"
                        print(f"{name} #{index} {method} ({model}): planned d {plan['goal_distance']:.2e} "
                              f"({len(plan['segments'])} segments{margin}), simulated d {sim['goal_distance']:.2e}, "
                              f"track {sim['tracking_distance']:.2e}, rtf {sim['realtime_factor']:.2f}"
                              f"{', path of segment(s) %s leaves the object' % sim['segments_leaving_object'] if sim['segments_leaving_object'] else ''}"
                              f"{', FAILED: ' + sim['failure'] if sim['failure'] else ''}", flush=True)
                    rows.append(run)
                with open(args.out, "w") as handle:
                    json.dump(rows, handle, indent=1)
    print()
    print(summarise(rows))
    print(f"\ntotal wall time {time.perf_counter() - began:.0f} s; rows in {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
