"""robustness (issue 15): plans executed in a simulated world that differs from the planner's model.

The planner plans with the nominal scenario; the station is built from a seeded perturbation of it
(drake_prepush.systems.perturbation: pusher friction +-30 %, finger friction or grasp force +-20 %,
object mass +-20 %, centre of mass offset up to 5 mm, pad radius +-20 %, each alone and all together),
and every plan runs in three execution modes on the same perturbed world: open loop, today's
corrections ("closed") and re-planning ("replan", drake_prepush.systems.replan). Compared: success
at 5e-4 and 6e-3 ([P] Sec. VI-B), the final goal distance, the number of re-plans and their planning
time (wall time; the simulated clock waits for the planner).

Objects: the Table II ones (sim_square, sim_t_shape, sim_l_shape) and sim_c_shape (the non-convex C
of the geometry work with the Table II square's mechanics). Per object `pairs` seeded start/goal pairs
(experiments.simulation.pairs), each planned once by the NLP with the simulation experiment's settings
(experiments.simulation.plan_pair; deterministic, so every task of a pair executes the same plan) and
per pair and kind one perturbation (seeded by the pair and the kind, shared by the three modes).

One task = object x kind x pair x mode, run through drake_prepush.experiments.campaign.run_campaign:
its row is appended to robustness.csv as it finishes, and resume=True skips finished tasks.
"""

from __future__ import annotations

import numpy as np

from drake_prepush.experiments import common

NAME = "robustness"
THRESHOLDS = (5e-4, 6e-3)
MODES = ("open", "closed", "replan")
OBJECTS = (*common.SIM_OBJECTS, "sim_c_shape")
LABELS = {**common.OBJECT_LABELS, "sim_c_shape": "C (non-convex)"}
MODE_LABELS = {"open": "open loop", "closed": "corrections", "replan": "re-planning"}
COLUMNS = ("object", "kind", "pair", "mode", "perturbation", "start", "goal", "planned_reached",
           "planned_distance", "segments", "sim_goal_distance", "failure", "replans", "replans_accepted",
           "replans_warm", "planning_time_s", "sim_time_s", "wall_time_s", "plan_error")


def task_key(task: dict) -> str:
    return f"{task['object']}/{task['kind']}/{task['pair']}/{task['mode']}"


def _plan(task: dict, scenario) -> dict:
    from drake_prepush.experiments.simulation import RRT_BUDGET_S, plan_pair
    return plan_pair("nlp", scenario, np.array(task["start"]), np.array(task["goal"]), task["seed"], RRT_BUDGET_S)


def _execute(plan: dict, world, model, mode: str):
    """The plan on a station built from `world`, the executor's model `model`: its ExecutionResult."""
    from drake_prepush.plan import executable_plan
    from drake_prepush.systems import ExecutionConfig, Executor, SimulationError, build_station

    executor = Executor(build_station(world), ExecutionConfig(mode=mode), model=model)
    try:
        return executor.run(executable_plan(plan, "<experiment robustness>"))
    except SimulationError as error:
        return error.result             # the run so far; it ends as a failure


def robustness_task(task: dict) -> dict:
    """One row: the pair planned on the nominal scenario, executed in `mode` on the perturbed world."""
    from drake_prepush.errors import PrepushError
    from drake_prepush.scenario import load_scenario
    from drake_prepush.systems.perturbation import WorldPerturbation

    model = load_scenario(task["object"])
    perturbation = WorldPerturbation(**{k: tuple(v) if k == "com" else v for k, v in task["perturbation"].items()})
    row = {key: task[key] for key in ("object", "kind", "pair", "mode", "start", "goal")}
    row.update(perturbation=perturbation.label(), planned_reached=False, planned_distance="", segments="",
               sim_goal_distance="", failure="", replans=0, replans_accepted=0, replans_warm=0, planning_time_s=0.0,
               sim_time_s="", wall_time_s="", plan_error="")
    try:
        plan = _plan(task, model)
    except PrepushError as error:
        row["plan_error"] = str(error).splitlines()[0]
        return row
    row.update(planned_reached=plan["reached"], planned_distance=plan["goal_distance"], segments=len(plan["segments"]))
    if not plan["segments"]:
        row["failure"] = "the plan has no segments"
        return row
    result = _execute(plan, perturbation.perturbed(model), model, task["mode"])
    row.update(sim_goal_distance=result.goal_distance, failure=result.failure or "", replans=len(result.replans),
               replans_accepted=sum(r.outcome == "accepted" for r in result.replans),
               replans_warm=sum(r.outcome == "accepted" and r.warm_start for r in result.replans),
               planning_time_s=result.planning_time_s, sim_time_s=result.sim_time_s,
               wall_time_s=result.wall_time_s)
    return row


def final_distances(group) -> np.ndarray:
    """Final goal distances; a run without one (no plan, diverged, failed task) is inf (fails both)."""
    d = np.array([common.number(r.get("sim_goal_distance", "")) for r in group], float)
    failed = np.array([bool(r.get("failure") or r.get("plan_error") or r.get("error")) for r in group], bool)
    return np.where(np.isfinite(d) & ~failed, d, np.inf)


def read_rows(csv_path) -> list[dict]:
    """The CSV's rows; a task that raised (a row with only `task` and `error`) gets its object, kind,
    pair and mode back from its key, so it counts as a failed run of its group."""
    rows = common.read_csv(csv_path)
    for row in rows:
        if not row.get("object"):
            row.update(zip(("object", "kind", "pair", "mode"), row["task"].split("/")))
    return rows


def table_from_csv(csv_path) -> tuple[list, list]:
    rows = read_rows(csv_path)
    header = ["object", "perturbation", "mode", "runs", "success @ 5e-4", "success @ 6e-3", "median final d",
              "re-plans (accepted)", "median planning s"]
    table = []
    for obj in dict.fromkeys(r["object"] for r in rows):
        for kind in dict.fromkeys(r["kind"] for r in rows if r["object"] == obj):
            for mode in MODES:
                group = [r for r in rows if r["object"] == obj and r["kind"] == kind and r["mode"] == mode]
                if group:
                    table.append(_table_row(obj, kind, mode, group))
    return header, table


def _table_row(obj: str, kind: str, mode: str, group: list) -> list:
    d, n = final_distances(group), len(group)
    replans = common.numbers(group, "replans")
    accepted = common.numbers(group, "replans_accepted")
    planning = common.numbers(group, "planning_time_s")
    median = float(np.median(d))
    return [LABELS.get(obj, obj), kind, MODE_LABELS[mode], str(n), f"{int((d <= THRESHOLDS[0]).sum())}/{n}",
            f"{int((d <= THRESHOLDS[1]).sum())}/{n}", common.fmt(median) if np.isfinite(median) else "failed",
            "-" if mode != "replan" else f"{int(np.nansum(replans))} ({int(np.nansum(accepted))})",
            "-" if mode != "replan" else common.fmt(common.quartiles(planning)[1], "f2")]


def plot(csv_path):
    """Left: final goal distance per kind and mode (failures at 1); right: success at 5e-4 per kind and mode."""
    rows = read_rows(csv_path)
    kinds = list(dict.fromkeys(r["kind"] for r in rows))
    figure, axes = common.new_figure(ncols=2, width_in=5.2)
    colours = {"open": "tab:red", "closed": "tab:blue", "replan": "tab:green"}
    for k, kind in enumerate(kinds):
        for j, mode in enumerate(MODES):
            group = [r for r in rows if r["kind"] == kind and r["mode"] == mode]
            if not group:
                continue
            d = final_distances(group)
            x = k + (j - 1) * 0.25
            label = MODE_LABELS[mode] if k == 0 else None
            axes[0][0].scatter(x + np.linspace(-0.05, 0.05, len(d)), np.where(np.isfinite(d), d, 1.0),
                               color=colours[mode], s=12, label=label)
            axes[0][1].bar(x, 100 * np.mean(d <= THRESHOLDS[0]), 0.22, color=colours[mode], label=label)
    for threshold in THRESHOLDS:
        axes[0][0].axhline(threshold, color="k", linestyle=":", linewidth=1)
    for axis in axes[0]:
        axis.set_xticks(range(len(kinds)))
        axis.set_xticklabels(kinds)
        axis.legend(fontsize=8)
    axes[0][0].set_yscale("log")
    axes[0][0].set_ylabel("final goal distance d (failures at 1)")
    axes[0][1].set_ylabel("success at 5e-4 (%)")
    axes[0][1].set_ylim(0, 110)
    figure.suptitle("Execution under model mismatch: open loop, corrections, re-planning", fontsize=10)
    return figure


def report(out_dir, settings: dict, workers: int = 2) -> tuple:
    """(header, rows, summary, notes, figure) from robustness.csv in out_dir."""
    from drake_prepush.systems.perturbation import COM_MAX_M, RANGES
    from drake_prepush.systems.replan import Replanning

    csv_path, header, table, _ = common.report_inputs(out_dir, NAME, table_from_csv)
    rows = read_rows(csv_path)
    summary = []
    for kind in dict.fromkeys(r["kind"] for r in rows):
        parts = []
        for mode in MODES:
            d = final_distances([r for r in rows if r["kind"] == kind and r["mode"] == mode])
            if d.size:
                parts.append(f"{MODE_LABELS[mode]} {int((d <= THRESHOLDS[0]).sum())}/{d.size}")
        replanned = [r for r in rows if r["kind"] == kind and r["mode"] == "replan"]
        counts = [int(np.nansum(common.numbers(replanned, key))) for key in ("replans", "replans_accepted",
                                                                          "replans_warm")]
        summary.append(f"{kind}, all objects, success at 5e-4: " + ", ".join(parts) + "."
                       + (f" Re-plans: {counts[0]}, {counts[1]} accepted ({counts[2]} of them warm-started)."
                          if replanned else ""))
    budget = Replanning()
    ranges = ", ".join(f"{name} x[{1 - w:g}, {1 + w:g}]" for name, w in RANGES.items())
    notes = [f"Perturbations (seeded, uniform): {ranges}, com offset up to {COM_MAX_M * 1e3:g} mm; 'all': every one "
             "at once. The planner and the executor's corrections and re-plans use the nominal scenario.",
             f"Re-planning: plan_nlp from the measured pose (restarts 0, force margin {budget.force_margin:g}, then "
             f"half, then 0), after each push and when the pose leaves a {budget.tube_m * 1e3:g} mm tube around "
             f"the push; a plan that reaches the goal within {budget.budget_s:g} s replaces the remaining plan "
             "unless the planner's model predicts the remaining plan does better from the measured pose "
             f"(reaching the goal, then the pushes' force margin up to {budget.force_margin:g}, then fewer "
             "switches: systems.replan.judge); planned from plan_nlp's own guess, then, when that plan is not "
             "accepted, warm-started from the remaining plan; else the remaining plan goes on with corrections; "
             f"at most {budget.max_replans} per run.",
             f"Planning time: wall time on the shared machine, {workers} simulation(s) at a time."]
    return header, table, summary, notes, plot(csv_path)


def settings_for(quick: bool, objects=None, pairs_per_object=None, kinds=None, modes=None) -> dict:
    from drake_prepush.errors import InputError
    from drake_prepush.systems.perturbation import KINDS

    kinds = list(kinds or (("friction", "all") if quick else KINDS))
    modes = list(modes or MODES)
    for kind in kinds:
        if kind not in KINDS:
            raise InputError(f"perturbation kind {kind!r}: expected one of {', '.join(KINDS)}")
    for mode in modes:
        if mode not in MODES:
            raise InputError(f"mode {mode!r}: expected one of {', '.join(MODES)}")
    if pairs_per_object is not None and (isinstance(pairs_per_object, bool) or int(pairs_per_object) != pairs_per_object
                                         or pairs_per_object < 1):
        raise InputError(f"pairs {pairs_per_object!r}: expected an integer >= 1 (start/goal pairs per object)")
    return {"objects": list(objects or (["sim_square"] if quick else OBJECTS)),
            "pairs": int(pairs_per_object or (1 if quick else 5)), "kinds": kinds, "modes": modes}


def tasks_for(settings: dict, seed: int) -> list:
    """The campaign's tasks, pair-major (an interrupted run still covers every object and kind)."""
    from drake_prepush.experiments.simulation import pairs
    from drake_prepush.scenario import load_scenario
    from drake_prepush.systems.perturbation import sample_perturbation

    chosen = {obj: pairs(load_scenario(obj), settings["pairs"], common.task_seed(seed, NAME, obj))
              for obj in settings["objects"]}
    tasks = []
    for index in range(settings["pairs"]):
        for obj in settings["objects"]:
            start, goal = chosen[obj][index]
            for kind in settings["kinds"]:
                perturbation = sample_perturbation(kind, common.task_seed(seed, NAME, obj, index, kind))
                for mode in settings["modes"]:
                    tasks.append({"object": obj, "kind": kind, "pair": index, "mode": mode,
                                  "start": start.tolist(), "goal": goal.tolist(),
                                  "seed": common.task_seed(seed, NAME, obj, index),
                                  "perturbation": {k: list(v) if k == "com" else v
                                                   for k, v in vars(perturbation).items()}})
    return tasks


def run_robustness(out_dir, quick: bool = False, workers: int = 2, seed: int = 0, *, objects=None,
                   pairs_per_object: int | None = None, kinds=None, modes=None, backend: str = "auto",
                   address: str | None = None, resume: bool = False) -> common.ExperimentResult:
    settings = settings_for(quick, objects, pairs_per_object, kinds, modes)     # bad settings: no folder made
    run = common.start_run(NAME, out_dir, quick, workers, seed, backend, address, resume)
    run.campaign(robustness_task, tasks_for(settings, seed), key=task_key, settings=settings, columns=COLUMNS,
                 preload=("drake_prepush.nlp.relax", "drake_prepush.systems.execute", "drake_prepush.plan"))
    return run.finish(report, settings)
