"""variables ([P] Table I): solve time and objective for the four variable sets, on the three objects.

Variable sets (drake_prepush.nlp.program): (xi, p) and (xi, p, T) are single
shooting (the states are a rollout of the twists), (xi, p, P) and
(xi, p, P, T) direct transcription (the states are variables tied by the
dynamics); "T" makes the horizon a variable. Each object gets `starts` seeded
starts where the grasp holds, the scenario's fixed goal, N = 3 and the
paper's weights; each (start, variable set) is one `plan_nlp` call with the
paper's pipeline (pipeline="paper": SNOPT, the relaxed solve, Eq. 10 rounding
and one polish; no search over other sequences, no restarts).

Reported per object and variable set: median and worst solve time (relaxed
solve + polish, wall clock; the one-off program build
apart), the relaxed objective (Eq. 14, corrected signs, at the relaxed
solution of the kept attempt), its goal term alone, the rounded plan's goal
distance d and the fraction reached (d <= epsilon and every check passing).
[P]'s Table I objective (e^-6, e^-7) can only be a goal distance: the path
term alone is lambda_p times the path length, about 1e-3 here.
"""

from __future__ import annotations

import time

import numpy as np

from drake_prepush.experiments import common

NAME = "variables"
VARIABLE_SETS = ("xi-p", "xi-p-T", "xi-p-P", "xi-p-P-T")
LABELS = {"xi-p": "(xi, p)", "xi-p-T": "(xi, p, T)", "xi-p-P": "(xi, p, P)", "xi-p-P-T": "(xi, p, P, T)"}


def _task(task: dict) -> dict:
    from drake_prepush.scenario import load_scenario
    from drake_prepush.nlp import SolveError

    scenario = load_scenario(task["object"])
    start, goal = np.array(task["start"]), np.array(task["goal"])
    row = {"object": task["object"], "variables": task["variables"], "instance": task["instance"],
           "start": task["start"]}
    began = time.perf_counter()
    try:
        plan, info, cpu_s, build_cpu_s = common.timed_plan_nlp(scenario, start, goal, steps=task["steps"],
                                                               variables=task["variables"], seed=task["seed"],
                                                               pipeline="paper")
    except SolveError as error:
        row.update(solve_time_s=time.perf_counter() - began, cpu_time_s="", build_cpu_s="",
                   build_time_s="", objective="", goal_term="",
                   goal_distance=scenario.goal_distance(start, goal), reached=False, status=str(error),
                   attempts="", kept="", pushers="")
        return row
    terms = info["relaxed_terms"]
    row.update(solve_time_s=plan["solve_time_s"], cpu_time_s=cpu_s, build_cpu_s=build_cpu_s,
               build_time_s=plan["build_time_s"],
               objective=float(sum(terms.values())), goal_term=float(terms["goal"]),
               goal_distance=plan["goal_distance"], reached=plan["reached"], status=info["relaxed_status"],
               attempts=info["attempts"], kept=info["kept"], pushers=common.plan_pushers(plan))
    return row


def table_from_csv(csv_path) -> tuple[list, list]:
    rows = common.read_results(csv_path)
    header = ["variables", "object", "runs", "median time (s)", "worst time (s)", "median CPU (s)",
              "relaxed objective",
              "goal term", "rounded d", "reached"]
    table = []
    for variables in VARIABLE_SETS:
        for obj in dict.fromkeys(r["object"] for r in rows):
            group = [r for r in rows if r["variables"] == variables and r["object"] == obj]
            if not group:
                continue
            times = common.numbers(group, "solve_time_s")
            table.append([LABELS[variables], common.OBJECT_LABELS.get(obj, obj), str(len(group)),
                          common.fmt(float(np.median(times)), "s"), common.fmt(float(np.max(times)), "s"),
                          common.fmt(float(np.median(common.numbers(group, "cpu_time_s"))), "s"),
                          common.fmt(common.quartiles(common.numbers(group, "objective"))[1]),
                          common.fmt(common.quartiles(common.numbers(group, "goal_term"))[1]),
                          common.fmt(float(np.median(common.numbers(group, "goal_distance")))),
                          f"{sum(r['reached'] == '1' for r in group)}/{len(group)}"])
    return header, table


def plot(csv_path):
    rows = common.read_results(csv_path)
    objects = list(dict.fromkeys(r["object"] for r in rows))
    figure, axes = common.new_figure(ncols=2, width_in=5.5)
    width = 0.8 / max(len(objects), 1)
    x = np.arange(len(VARIABLE_SETS))
    for k, obj in enumerate(objects):
        stats = np.array([common.quartiles([common.number(r["solve_time_s"]) for r in rows
                                            if r["object"] == obj and r["variables"] == v]) for v in VARIABLE_SETS])
        offset = x + (k - (len(objects) - 1) / 2) * width
        label = common.OBJECT_LABELS.get(obj, obj)
        axes[0][0].bar(offset, stats[:, 1], width, yerr=[stats[:, 1] - stats[:, 0], stats[:, 2] - stats[:, 1]],
                       capsize=2, label=label)
        distances = [[max(common.number(r["goal_distance"]), 1e-12) for r in rows
                      if r["object"] == obj and r["variables"] == v] for v in VARIABLE_SETS]
        parts = axes[0][1].boxplot(distances, positions=offset, widths=width * 0.9, patch_artist=True,
                                   manage_ticks=False, showfliers=True)
        colour = f"C{k}"
        for box in parts["boxes"]:
            box.set_facecolor(colour)
            box.set_alpha(0.6)
    for axis in axes[0]:
        axis.set_xticks(x)
        axis.set_xticklabels([LABELS[v] for v in VARIABLE_SETS])
    axes[0][0].set_yscale("log")
    axes[0][0].set_ylabel("solve time (s): median, IQR")
    axes[0][0].legend(fontsize=8)
    axes[0][1].set_yscale("log")
    axes[0][1].set_ylabel("rounded goal distance d")
    eps = 1e-4
    axes[0][1].axhline(eps, color="k", linestyle=":", linewidth=1)
    figure.suptitle("Variable sets (Table I): time and goal distance, N = 3", fontsize=10)
    return figure



def report(out_dir, settings: dict, workers: int = 2) -> tuple:
    """(header, rows, summary, notes, figure) from NAME.csv in out_dir: what run_variables writes, and what
    scripts/make_experiments_md.py regenerates from a finished run."""
    csv_path, header, table, _ = common.report_inputs(out_dir, NAME, table_from_csv)
    notes = ["Time: relaxed solve + polish, the paper's pipeline (wall clock, shared 2-core machine); the "
             "program is built once per object and variable set and reused (build time in the CSV). CPU: process "
             "CPU seconds of the plan_nlp call (rollout and checks included), the relaxed program built before "
             "it (common.timed_plan_nlp); CPU time does not grow with the machine's load, wall time does.",
             "Relaxed objective: Eq. 14 with the corrected entropy sign at the relaxed solution; goal term: its "
             "smoothed lambda_s ||dxz|| + lambda_theta |dtheta| part; rounded d: the exact goal distance of the "
             "rounded, polished rollout.",
             "The paper's Table I (SLSQP, finite differences) reports 20-39 s per solve and objectives e^-6..e^-7."]
    summary = []
    return header, table, summary, notes, plot(csv_path)


def run_variables(out_dir, quick: bool = False, workers: int = 2, seed: int = 0, *, backend: str = "auto",
                  address: str | None = None, resume: bool = False, starts: int | None = None, objects=None,
                  steps: int = 3) -> common.ExperimentResult:
    run = common.start_run(NAME, out_dir, quick, workers, seed, backend, address, resume)
    # Quick: the square and one start; single shooting takes 10-40 s per solve on a loaded machine.
    objects = objects or (["square"] if quick else common.OBJECTS)
    settings = {"objects": list(objects), "starts": starts or (1 if quick else 20), "N": steps,
                "variable_sets": list(VARIABLE_SETS), "solver": "snopt"}
    tasks = []
    for obj, scenario, poses in common.object_starts(NAME, seed, settings["objects"], settings["starts"]):
        for index, start in enumerate(poses):
            for variables in VARIABLE_SETS:
                tasks.append({"object": obj, "variables": variables, "instance": index, "start": start.tolist(),
                              "goal": scenario.problem.goal.tolist(), "steps": steps,
                              "seed": common.task_seed(seed, NAME, obj, index)})
    run.campaign(_task, tasks, lambda t: common.task_key(t["object"], t["instance"], t["variables"], task=t), settings,
                 preload=("drake_prepush.nlp.relax",))
    return run.finish(report, settings)
