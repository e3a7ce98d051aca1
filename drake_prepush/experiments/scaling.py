"""scaling: NLP solve time and success against the number of steps N and the number of pushers M.

Two sweeps, each on the three objects with `starts` seeded starts where the
grasp holds and the scenario's fixed goal, (xi, p, P, T), SNOPT, the paper's
weights, `plan_nlp` defaults (polish, up to two restarts):

* steps: N in (3, 5, 10, 20, 40) with the scenario's four pushers;
* pushers: M in (2, 4, 8) at N = 3. The scenarios are built with
  `scenario_from_dict` on a modified `to_dict()`:
  - M = 2: the floor and the left wall only (a perpendicular pair, as a
    fixture with two faces);
  - M = 4: the bundled floor, ceiling, left and right walls;
  - M = 8: those four plus four inclined faces with inward normals
    (+-1, +-1)/sqrt(2) and the same friction. Their support on these polygons
    is a single corner, so each is a point contact (`support_segment` gives a
    degenerate segment), a fixture corner pushing an object corner.

Time is the plan's solve time (relaxed solve + polish + restarts, wall clock)
and the CPU seconds of the call (common.timed_plan_nlp); the build (symbolic
construction of the relaxed program, once per object, N and M) is reported
apart. On a shared machine CPU time is the steadier of the two.
Growth exponents are least-squares slopes of log(median time) against
log(N) or log(M) over the sweep (pooled over objects, and per object).
"""

from __future__ import annotations

import copy
import math
import time

import numpy as np

from drake_prepush.experiments import common

NAME = "scaling"
STEPS = (3, 5, 10, 20, 40)
PUSHERS = (2, 4, 8)
QUICK_STEPS = (3, 10)
QUICK_PUSHERS = (2, 8)


def scenario_with_pushers(scenario, count: int):
    """The scenario with 2, 4 or 8 pushers (module docstring), through scenario_from_dict."""
    from drake_prepush.scenario import scenario_from_dict

    data = copy.deepcopy(scenario.to_dict())
    faces = data["pushers"]
    by_name = {p["name"]: p for p in faces}
    if count == 2:
        chosen = [by_name["floor"], by_name["left_wall"]]
    elif count == 4:
        chosen = faces
    elif count == 8:
        friction = faces[0]["friction"]
        inclined = [{"name": f"inclined_{sx}{sz}", "normal": [sx_v / math.sqrt(2), sz_v / math.sqrt(2)],
                     "friction": friction}
                    for sx, sx_v in (("p", 1.0), ("m", -1.0)) for sz, sz_v in (("p", 1.0), ("m", -1.0))]
        chosen = faces + inclined
    else:
        raise common.InputError(f"pushers = {count}: expected 2, 4 or 8")
    # Contacts are recomputed from the normals by scenario_from_dict.
    data["pushers"] = [{"name": p["name"], "normal": p["normal"], "friction": p["friction"]} for p in chosen]
    return scenario_from_dict(data, f"{scenario.name} with {count} pushers")


def _task(task: dict) -> dict:
    from drake_prepush.scenario import load_scenario
    from drake_prepush.nlp import SolveError

    scenario = scenario_with_pushers(load_scenario(task["object"]), task["M"])
    start, goal = np.array(task["start"]), np.array(task["goal"])
    row = {key: task[key] for key in ("sweep", "object", "N", "M", "instance")}
    began = time.perf_counter()
    try:
        plan, info, cpu_s, build_cpu_s = common.timed_plan_nlp(scenario, start, goal, steps=task["N"],
                                                               seed=task["seed"])
    except SolveError as error:
        row.update(solve_time_s=time.perf_counter() - began, cpu_time_s="", build_cpu_s="",
                   build_time_s="", goal_distance="", reached=False, attempts="", status=str(error))
        return row
    row.update(solve_time_s=plan["solve_time_s"], cpu_time_s=cpu_s, build_cpu_s=build_cpu_s,
               build_time_s=plan["build_time_s"], goal_distance=plan["goal_distance"], reached=plan["reached"],
               attempts=info["attempts"], status=info["relaxed_status"])
    return row


def growth_exponent(sizes, times) -> float:
    """Slope b of log t = a + b log size (least squares over the finite, positive points)."""
    sizes, times = np.asarray(sizes, float), np.asarray(times, float)
    keep = np.isfinite(times) & (times > 0)
    if keep.sum() < 2:
        return math.nan
    return float(np.polyfit(np.log(sizes[keep]), np.log(times[keep]), 1)[0])


def _medians(rows, sweep, key, obj=None, column="solve_time_s"):
    sizes = sorted({int(r[key]) for r in rows if r["sweep"] == sweep})
    medians = []
    for size in sizes:
        values = [common.number(r[column]) for r in rows
                  if r["sweep"] == sweep and int(r[key]) == size and (obj is None or r["object"] == obj)]
        medians.append(float(np.median(values)) if values else math.nan)
    return sizes, medians


def exponents(rows) -> dict:
    """{(sweep, object or 'all', column): exponent}."""
    out = {}
    for sweep, key in (("steps", "N"), ("pushers", "M")):
        if not any(r["sweep"] == sweep for r in rows):
            continue
        for obj in [None] + list(dict.fromkeys(r["object"] for r in rows)):
            for column in ("solve_time_s", "cpu_time_s"):
                sizes, medians = _medians(rows, sweep, key, obj, column)
                out[(sweep, obj or "all", column)] = growth_exponent(sizes, medians)
    return out


def table_from_csv(csv_path) -> tuple[list, list]:
    rows = common.read_results(csv_path)
    header = ["sweep", "N", "M", "object", "runs", "median time (s)", "worst time (s)", "median CPU (s)",
              "build CPU (s)", "reached", "median d"]
    table = []
    for sweep, key in (("steps", "N"), ("pushers", "M")):
        for size in sorted({int(r[key]) for r in rows if r["sweep"] == sweep}):
            for obj in dict.fromkeys(r["object"] for r in rows):
                group = [r for r in rows if r["sweep"] == sweep and int(r[key]) == size and r["object"] == obj]
                if not group:
                    continue
                times = common.numbers(group, "solve_time_s")
                table.append([sweep, group[0]["N"], group[0]["M"], common.OBJECT_LABELS.get(obj, obj),
                              str(len(group)), common.fmt(float(np.median(times)), "s"),
                              common.fmt(float(np.max(times)), "s"),
                              common.fmt(float(np.median(common.numbers(group, "cpu_time_s"))), "s"),
                              # The build runs once per worker process: its largest value is the cost.
                              common.fmt(float(np.nanmax(common.numbers(group, "build_cpu_s"))), "s"),
                              f"{sum(r['reached'] == '1' for r in group)}/{len(group)}",
                              common.fmt(common.quartiles(common.numbers(group, "goal_distance"))[1])])
    return header, table


def exponent_lines(csv_path) -> list[str]:
    rows = common.read_results(csv_path)
    found = exponents(rows)
    lines = []
    for sweep, symbol in (("steps", "N"), ("pushers", "M")):
        if (sweep, "all", "solve_time_s") not in found:
            continue
        per_object = ", ".join(f"{common.OBJECT_LABELS.get(o, o)} {found[(sweep, o, 'solve_time_s')]:.2f}"
                               for o in dict.fromkeys(r["object"] for r in rows))
        lines.append(f"Growth exponent of the median solve time in {symbol}: "
                     f"{found[(sweep, 'all', 'solve_time_s')]:.2f} (pooled; CPU time "
                     f"{found[(sweep, 'all', 'cpu_time_s')]:.2f}); per object: {per_object}.")
    return lines


def plot(csv_path):
    from matplotlib.ticker import NullFormatter

    rows = common.read_results(csv_path)
    objects = list(dict.fromkeys(r["object"] for r in rows))
    figure, axes = common.new_figure(ncols=2, nrows=2, width_in=5.0, height_in=3.0)
    for col, (sweep, key, label) in enumerate((("steps", "N", "number of steps N (4 pushers)"),
                                                ("pushers", "M", "number of pushers M (N = 3)"))):
        time_axis, success_axis = axes[0][col], axes[1][col]
        for k, obj in enumerate(objects):
            sizes = sorted({int(r[key]) for r in rows if r["sweep"] == sweep})
            stats = np.array([common.quartiles([common.number(r["solve_time_s"]) for r in rows
                                                if r["sweep"] == sweep and int(r[key]) == s and r["object"] == obj])
                              for s in sizes])
            if not len(stats):
                continue
            name = common.OBJECT_LABELS.get(obj, obj)
            time_axis.plot(sizes, stats[:, 1], marker="o", color=f"C{k}", label=name)
            time_axis.fill_between(sizes, stats[:, 0], stats[:, 2], color=f"C{k}", alpha=0.2)
            success = [np.mean([r["reached"] == "1" for r in rows
                                if r["sweep"] == sweep and int(r[key]) == s and r["object"] == obj]) for s in sizes]
            success_axis.plot(sizes, 100 * np.array(success), marker="o", color=f"C{k}", label=name)
        sizes, medians = _medians(rows, sweep, key)
        b = growth_exponent(sizes, medians)
        time_axis.plot(sizes, medians, "k--", label=f"all, exponent {b:.2f}")
        for axis in (time_axis, success_axis):
            axis.set_xscale("log")
            axis.xaxis.set_minor_formatter(NullFormatter())
            axis.set_xticks(sizes)
            axis.set_xticklabels([str(s) for s in sizes])
            axis.set_xlabel(label)
        time_axis.set_yscale("log")
        time_axis.set_ylabel("solve time (s): median, IQR")
        time_axis.legend(fontsize=7)
        success_axis.set_ylabel("reached (%)")
        success_axis.set_ylim(-5, 105)
    figure.suptitle("NLP scaling: solve time and success", fontsize=10)
    return figure



def report(out_dir, settings: dict, workers: int = 2) -> tuple:
    """(header, rows, summary, notes, figure) from NAME.csv in out_dir: what run_scaling writes, and what
    scripts/make_experiments_md.py regenerates from a finished run."""
    csv_path, header, table, _ = common.report_inputs(out_dir, NAME, table_from_csv)
    summary = exponent_lines(csv_path)
    notes = ["Solve time: relaxed + polish + restarts, wall clock on a shared 2-core machine; CPU: process CPU "
             "seconds of the plan_nlp call (the relaxed program built before it, common.timed_plan_nlp); build CPU: "
             "the one-off symbolic construction of the relaxed program (largest over the worker processes).",
             "M = 2: floor and left wall; M = 8: the four faces plus four inclined faces (normals (+-1, +-1)/sqrt 2) "
             "that touch the object at a corner (point contacts), all with the scenario's friction.",
             "Exponent: slope of log(median time) against log(size), least squares."]
    return header, table, summary, notes, plot(csv_path)


def run_scaling(out_dir, quick: bool = False, workers: int = 2, seed: int = 0, *, backend: str = "auto",
                address: str | None = None, resume: bool = False, starts: int | None = None, objects=None,
                steps=None, pushers=None) -> common.ExperimentResult:
    run = common.start_run(NAME, out_dir, quick, workers, seed, backend, address, resume)
    settings = {"objects": list(objects or (["square"] if quick else common.OBJECTS)),
                # 3 starts per object in the full run: at N = 40 one solve takes minutes on this shared machine.
                "starts": starts or (1 if quick else 3),
                "N": list(steps or (QUICK_STEPS if quick else STEPS)),
                "M": list(pushers or (QUICK_PUSHERS if quick else PUSHERS)), "variables": "xi-p-P-T"}
    tasks = []
    for obj, scenario, poses in common.object_starts(NAME, seed, settings["objects"], settings["starts"]):
        jobs = [("steps", N, 4) for N in settings["N"]] + [("pushers", 3, M) for M in settings["M"]]
        for sweep, N, M in jobs:
            for index, start in enumerate(poses):
                tasks.append({"sweep": sweep, "object": obj, "N": N, "M": M, "instance": index,
                              "start": start.tolist(), "goal": scenario.problem.goal.tolist(),
                              "seed": common.task_seed(seed, NAME, obj, index)})
    # Largest programs first so the workers finish together (the CSV keeps this order).
    tasks.sort(key=lambda t: -t["N"] * t["M"])
    run.campaign(_task, tasks, lambda t: common.task_key(t["sweep"], t["object"], t["N"], t["M"], t["instance"],
                                                         task=t), settings, preload=("drake_prepush.nlp.relax",))
    return run.finish(report, settings)
