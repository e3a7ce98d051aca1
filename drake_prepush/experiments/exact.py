"""exact: the exact mixed-integer program (branch-and-bound, SCIP) against the entropy relaxation.

Per object (square, T, L), `instances` seeded start/goal pairs from
`experiments.compare.sample_instances` (pad positions where the grasp holds,
|theta| <= 0.2 rad), each run through `experiments.compare.compare` (issue 4,
the function behind `prepush compare`): the relaxation (`plan_nlp`, rounded and
polished), the exact program of Eq. 6-8 by branch-and-bound (SNOPT node
solves, LOCAL bounds) and, when pyscipopt is installed, by SCIP warm-started
from the branch-and-bound incumbent (a GLOBAL bound and gap). Every cost is
Eq. 6a on the method's rounded, checked rollout (goal distance + lambda_p *
path length + lambda_kl * switches). One instance per task, so the two
workers share them; N = 3, four pushers, the paper's weights.
"""

from __future__ import annotations

import numpy as np

from drake_prepush.experiments import common, compare

NAME = "exact"


def _task(task: dict) -> dict:
    from drake_prepush.scenario import load_scenario

    scenario = load_scenario(task["object"])
    pair = (np.array(task["start"]), np.array(task["goal"]))
    row = compare.compare(scenario, 1, task["seed"], steps=task["steps"], scip_solver=task["scip"],
                        scip_time_s=task["scip_time_s"], bnb_budget_s=task["bnb_time_s"], pairs=[pair])[0]
    row = {"object": task["object"], **row, "instance": task["instance"]}
    for key in ("scip_sequence", "scip_cost", "scip_goal_distance", "scip_reached", "scip_status", "scip_time_s",
                "scip_nodes", "scip_bound", "scip_gap", "scip_certified"):
        row.setdefault(key, "")
    row.setdefault("relaxed_error", "")
    return {key: ("" if value is None else value) for key, value in row.items()}


def _flag(text: str) -> bool:
    return text in ("1", "True", "yes")


def _exact_reached(row: dict) -> bool:
    """compare.exact_reached on a CSV row (strings)."""
    typed = {"exact_cost": None if row["exact_cost"] == "" else common.number(row["exact_cost"])}
    for prefix in ("bnb", "scip"):
        cost = row.get(f"{prefix}_cost", "")
        typed[f"{prefix}_cost"] = None if cost == "" else common.number(cost)
        typed[f"{prefix}_reached"] = _flag(row.get(f"{prefix}_reached", ""))
    return compare.exact_reached(typed)


def table_from_csv(csv_path) -> tuple[list, list]:
    rows = common.read_results(csv_path)
    header = ["object", "instances", "relaxed within 1%", "same sequence", "median relaxed cost",
              "median exact cost", "median relaxed d", "median B&B d", "reached relaxed / B&B",
              "median relaxed s", "median B&B s", "median B&B nodes", "SCIP certified", "median SCIP gap",
              "median SCIP s"]
    table = []
    for obj in dict.fromkeys(r["object"] for r in rows):
        group = [r for r in rows if r["object"] == obj]
        n = len(group)
        scip_rows = [r for r in group if r["scip_status"] != ""]
        table.append([
            common.OBJECT_LABELS.get(obj, obj), str(n),
            f"{sum(_flag(r['within_tol']) for r in group)}/{n}", f"{sum(_flag(r['agree']) for r in group)}/{n}",
            common.fmt(common.quartiles(common.numbers(group, "relaxed_cost"))[1]),
            common.fmt(common.quartiles(common.numbers(group, "exact_cost"))[1]),
            common.fmt(common.quartiles(common.numbers(group, "relaxed_goal_distance"))[1]),
            common.fmt(common.quartiles(common.numbers(group, "bnb_goal_distance"))[1]),
            f"{sum(_flag(r['relaxed_reached']) for r in group)} / {sum(_flag(r['bnb_reached']) for r in group)}",
            common.fmt(common.quartiles(common.numbers(group, "relaxed_time_s"))[1], "s"),
            common.fmt(common.quartiles(common.numbers(group, "bnb_time_s"))[1], "s"),
            common.fmt(common.quartiles(common.numbers(group, "bnb_nodes"))[1], "s"),
            f"{sum(_flag(r['scip_certified']) for r in scip_rows)}/{len(scip_rows)}" if scip_rows else "not run",
            common.fmt(common.quartiles(common.numbers(scip_rows, "scip_gap"))[1]) if scip_rows else "n/a",
            common.fmt(common.quartiles(common.numbers(scip_rows, "scip_time_s"))[1], "s") if scip_rows else "n/a"])
    return header, table


def plot(csv_path):
    rows = common.read_results(csv_path)
    objects = list(dict.fromkeys(r["object"] for r in rows))
    figure, axes = common.new_figure(ncols=2, width_in=5.0)
    low, high = np.inf, 0.0
    for k, obj in enumerate(objects):
        group = [r for r in rows if r["object"] == obj]
        relaxed, exact = common.numbers(group, "relaxed_cost"), common.numbers(group, "exact_cost")
        keep = np.isfinite(relaxed) & np.isfinite(exact)
        axes[0][0].scatter(exact[keep], relaxed[keep], color=f"C{k}", label=common.OBJECT_LABELS.get(obj, obj))
        if keep.any():
            low, high = min(low, exact[keep].min(), relaxed[keep].min()), max(high, exact[keep].max(),
                                                                              relaxed[keep].max())
    if high > 0:
        line = np.array([low, high])
        axes[0][0].plot(line, line, "k-", linewidth=0.8, label="equal cost")
        axes[0][0].plot(line, 1.01 * line, "k:", linewidth=0.8, label="+1%")
    axes[0][0].set_xscale("log")
    axes[0][0].set_yscale("log")
    axes[0][0].set_xlabel("exact cost (best of B&B, SCIP)")
    axes[0][0].set_ylabel("relaxation's rounded cost")
    axes[0][0].legend(fontsize=7)
    columns = [("relaxed_time_s", "relaxed"), ("bnb_time_s", "B&B"), ("scip_time_s", "SCIP")]
    data, labels = [], []
    for column, label in columns:
        values = common.numbers(rows, column)
        values = values[np.isfinite(values)]
        if values.size:
            data.append(values)
            labels.append(label)
    if data:
        axes[0][1].boxplot(data, tick_labels=labels) if _has_tick_labels() else axes[0][1].boxplot(data, labels=labels)
    axes[0][1].set_yscale("log")
    axes[0][1].set_ylabel("time per instance (s), all objects")
    figure.suptitle("Exact program vs relaxation (Eq. 6a cost on each rounded rollout), N = 3", fontsize=10)
    return figure


def _has_tick_labels() -> bool:
    import inspect

    import matplotlib.axes
    return "tick_labels" in inspect.signature(matplotlib.axes.Axes.boxplot).parameters



def report(out_dir, settings: dict, workers: int = 2) -> tuple:
    """(header, rows, summary, notes, figure) from NAME.csv in out_dir: what run_exact writes, and what
    scripts/make_experiments_md.py regenerates from a finished run."""
    csv_path, header, table, csv_rows = common.report_inputs(out_dir, NAME, table_from_csv)
    n = len(csv_rows)
    ratios = common.numbers(csv_rows, "time_ratio")
    summary = [f"All objects: the relaxation's rounded plan is within 1% of the exact cost on "
               f"{sum(_flag(r['within_tol']) for r in csv_rows)}/{n} instances, with the same pusher sequence on "
               f"{sum(_flag(r['agree']) for r in csv_rows)}/{n}; median time ratio B&B / relaxation "
               f"{common.fmt(common.quartiles(ratios)[1], 's')}."]
    reaching = [r for r in csv_rows if _exact_reached(r)]
    worse = [r for r in csv_rows if not _flag(r["within_tol"])]
    short = [r for r in worse if not _exact_reached(r)]
    switching = [r for r in short if _flag(r["relaxed_reached"])
                 and compare.sequence_switches(r["relaxed_sequence"])
                 > compare.sequence_switches(r["bnb_sequence"])]
    summary.append(f"Where the exact plan reaches the goal ({len(reaching)}/{n} instances) the relaxation is within "
                   f"1% on {sum(_flag(r['within_tol']) for r in reaching)}/{len(reaching)}. In {len(short)} of the "
                   f"{len(worse)} misses the exact optimum stops short of the goal (a switch costs lambda_kl in "
                   f"Eq. 6a, more than the distance left); in {len(switching)} of those the relaxed plan switches "
                   f"pushers more often than the exact plan and reaches the goal.")
    if worse:
        summary.append("Not within 1%: " + "; ".join(
            f"{common.OBJECT_LABELS.get(r['object'], r['object'])} #{r['instance']} relaxed "
            f"{r['relaxed_sequence'] or '-'} {common.fmt(common.number(r['relaxed_cost']))} vs exact "
            f"{r['bnb_sequence'] or '-'} {common.fmt(common.number(r['exact_cost']))}" for r in worse) + ".")
    notes = ["Branch-and-bound bounds are local (non-convex node problems, SNOPT); SCIP's bounds are global "
             f"(time limit {settings['scip_time_s']:g} s per instance), so 'certified' means a global optimum.",
             "Costs: Eq. 6a on each method's rounded rollout (exact.plan_cost); exact cost: the best of B&B and SCIP.",
             f"Times: wall clock on the shared 2-core machine, {workers} instance(s) at a time."]
    return header, table, summary, notes, plot(csv_path)


def run_exact(out_dir, quick: bool = False, workers: int = 2, seed: int = 0, *, backend: str = "auto",
              address: str | None = None, resume: bool = False, instances: int | None = None, objects=None,
              scip_time_s: float | None = None, bnb_time_s: float | None = None,
              steps: int = 3) -> common.ExperimentResult:
    from drake_prepush.minlp import scip
    from drake_prepush.scenario import load_scenario

    run = common.start_run(NAME, out_dir, quick, workers, seed, backend, address, resume)
    settings = {"objects": list(objects or (["square"] if quick else common.OBJECTS)),
                "instances": instances or (1 if quick else 10), "N": steps,
                "scip": bool(scip.available()), "scip_time_s": float(scip_time_s or (5.0 if quick else 30.0)),
                "bnb_time_s": float(bnb_time_s or (20.0 if quick else 60.0))}
    tasks = []
    for obj in settings["objects"]:
        scenario = load_scenario(obj)
        for index, (start, goal) in enumerate(compare.sample_instances(scenario, settings["instances"],
                                                                     common.task_seed(seed, NAME, obj))):
            tasks.append({"object": obj, "instance": index, "start": start.tolist(), "goal": goal.tolist(),
                          "steps": steps, "scip": settings["scip"], "scip_time_s": settings["scip_time_s"],
                          "bnb_time_s": settings["bnb_time_s"], "seed": common.task_seed(seed, NAME, obj, index)})
    run.campaign(_task, tasks, lambda t: common.task_key(t["object"], t["instance"], task=t), settings,
                 preload=("drake_prepush.nlp.relax", "drake_prepush.minlp.exact", "drake_prepush.minlp.scip",
                          "drake_prepush.experiments.compare"))
    return run.finish(report, settings)
