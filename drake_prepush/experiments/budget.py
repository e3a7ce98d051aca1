"""budget ([P] Fig. 5): goal distance against computational budget, NLP and RRT-MC, on the same starts.

Per object (square, T, L): the scenario's fixed goal and `starts` seeded start
states where the grasp holds (common.holding_starts), the paper's weights,
N = 3, four pushers, epsilon = 1e-4.

* NLP: the budget is the solver's iteration limit. Each instance is solved
  with SNOPT major-iteration limits 1, 2, 3, 5, 7, 10, 15, 20, 30, 50, 100 on
  the relaxed solve and the polish (no restarts) and finally with the
  planner's defaults (its own limits and seeded restarts). The distance after a budget b is that of the strongest of
  these runs whose measured solve time (relaxed solve + polish, wall clock; the
  one-off program build is excluded, the program is reused across starts) is
  at most b, i.e. what one run with the right limit would have returned; before
  any run fits, the pad is still at the start. Iteration-limited solves are
  not monotone, so the curve can rise between budgets.
* RRT-MC: ONE run per instance at the largest budget (the cap); the distance
  after a smaller budget b is read off that run's anytime history (the best
  node distance at elapsed time b). For a seed the samples and nodes come in a
  fixed order, so a shorter run would have stopped on the same tree up to
  wall-clock jitter.

The paper's axis runs to 160 s; this machine (2 shared cores) cannot run
60 RRT instances of 160 s in a session, so the full run caps the budget at
`cap_s` (60 s by default) and the table and figure say so. Distances are
the paper's d = 0.9 ||dxz|| + 0.1 |dtheta| of the rounded (NLP) or tree (RRT)
rollout.
"""

from __future__ import annotations

import math
import time

import numpy as np

from drake_prepush.experiments import common

NAME = "budget"
ITERATION_LIMITS = (1, 2, 3, 5, 7, 10, 15, 20, 30, 50, 100)
QUICK_ITERATION_LIMITS = (1, 3, 10, 30)
TABLE_BUDGETS = (0.01, 0.1, 1.0, 10.0)
RRT_STEP_M = 0.01
RRT_GOAL_BIAS = 0.1


def settings_for(quick: bool, cap_s: float | None, starts: int | None) -> dict:
    cap = cap_s if cap_s is not None else (2.0 if quick else 60.0)
    return {"objects": list(common.OBJECTS), "starts": starts or (2 if quick else 20), "cap_s": float(cap),
            "iteration_limits": list(QUICK_ITERATION_LIMITS if quick else ITERATION_LIMITS),
            "N": 3, "rrt_step_m": RRT_STEP_M, "rrt_goal_bias": RRT_GOAL_BIAS}


def budget_grid(cap_s: float) -> np.ndarray:
    """Log-spaced budgets from 0.01 s to the cap, four per decade, plus the table's and the cap."""
    count = int(math.ceil(4 * math.log10(cap_s / 0.01))) + 1
    grid = set(np.round(np.geomspace(0.01, cap_s, max(count, 2)), 6).tolist())
    grid |= {b for b in TABLE_BUDGETS if b <= cap_s} | {float(cap_s)}
    return np.array(sorted(grid))


def iteration_limited(settings_class, limit: int):
    """Solver settings whose every solve (relaxed and, where the planner has a separate limit, the
    polish) stops after `limit` SNOPT major iterations."""
    import dataclasses

    names = {f.name for f in dataclasses.fields(settings_class)}
    limits = {name: int(limit) for name in ("major_iterations", "polish_major_iterations") if name in names}
    return settings_class(**limits)


def _nlp_task(task: dict) -> dict:
    """One NLP run of an instance with one setting (an iteration limit, or the planner's defaults)."""
    from drake_prepush.scenario import load_scenario
    from drake_prepush.nlp import SolveError, SolverSettings, plan_nlp

    scenario = load_scenario(task["object"])
    start, goal = np.array(task["start"]), np.array(task["goal"])
    d_start = scenario.goal_distance(start, goal)
    limit = task["iterations"]
    kwargs = {} if limit is None else {"settings": iteration_limited(SolverSettings, limit), "restarts": 0}
    began, cpu = time.perf_counter(), time.process_time()
    try:
        plan, _ = plan_nlp(scenario, start, goal, steps=3, seed=task["seed"], **kwargs)
        row = {"solve_time_s": plan["solve_time_s"], "solve_cpu_s": plan.get("solve_cpu_s", ""),
               "goal_distance": plan["goal_distance"], "reached": plan["reached"], "status": plan["status"]}
    except SolveError as error:
        # No usable point: the pad stays at the start; the time spent still counts.
        row = {"solve_time_s": time.perf_counter() - began, "solve_cpu_s": "", "goal_distance": d_start,
               "reached": False, "status": f"SolveError: {error}"}
    # The machine is shared: the CPU share this process got says how much the load slowed it.
    row["cpu_share"] = (time.process_time() - cpu) / max(time.perf_counter() - began, 1e-9)
    return {**_instance_columns(task, "nlp", d_start), **row, "nodes": "", "iterations": ""}


def _instance_columns(task: dict, method: str, start_distance: float) -> dict:
    return {"object": task["object"], "instance": task["instance"], "method": method, "setting": task["setting"],
            "rank": task["rank"], "start_distance": start_distance, "start": task["start"]}


HISTORY = ("history_time_s", "history_distance", "history_nodes", "history_iterations")


def _rrt_task(task: dict) -> dict:
    """One RRT-MC run at the cap: its final state, and its anytime history in the HISTORY columns
    (space-separated, one entry per improvement; `history_rows` expands them)."""
    from drake_prepush.rrt import plan_rrt
    from drake_prepush.scenario import load_scenario

    scenario = load_scenario(task["object"])
    start, goal = np.array(task["start"]), np.array(task["goal"])
    began, cpu = time.perf_counter(), time.process_time()
    plan, _ = plan_rrt(scenario, start, goal, budget_s=task["cap_s"], step=RRT_STEP_M, goal_bias=RRT_GOAL_BIAS,
                       seed=task["seed"])
    # RRT-MC's budget is wall time: on a shared machine the tree grows by the CPU share it gets.
    cpu_share = (time.process_time() - cpu) / max(time.perf_counter() - began, 1e-9)
    history = np.array(plan["best_distance_history"], dtype=float).reshape(-1, 4)
    elapsed, best, nodes, iterations = history[-1]
    row = {**_instance_columns(task, "rrt", scenario.goal_distance(start, goal)),
           "solve_time_s": elapsed, "solve_cpu_s": "", "goal_distance": best,
           "reached": best <= scenario.problem.epsilon, "status": plan["status"], "cpu_share": cpu_share,
           "nodes": int(nodes), "iterations": int(iterations)}
    for name, column in zip(HISTORY, history.T):
        row[name] = [float(v) for v in column] if name in HISTORY[:2] else [int(v) for v in column]
    return row


def history_rows(raw_rows: list[dict]) -> list[dict]:
    """The raw runs with every RRT-MC run expanded into one row per history entry (rank = its index,
    solve_time_s, goal_distance, nodes and iterations those of that entry; status, reached and
    cpu_share the run's): what `distance_at` reads."""
    out = []
    for row in raw_rows:
        if row["method"] != "rrt" or HISTORY[0] not in row:     # runs before campaigns: a row per entry
            out.append(row)
            continue
        columns = [row[name].split() for name in HISTORY]
        for rank, (elapsed, best, nodes, iterations) in enumerate(zip(*columns)):
            out.append({**{k: v for k, v in row.items() if k not in HISTORY}, "rank": str(rank),
                        "solve_time_s": elapsed, "goal_distance": best, "nodes": nodes, "iterations": iterations})
    return out


def _run_task(task: dict) -> dict:
    return _nlp_task(task) if task["method"] == "nlp" else _rrt_task(task)


def _clock_time(row: dict, clock: str) -> float:
    """A raw run's time on the wall clock or the CPU clock.

    NLP: the plan's solve_time_s (wall) or solve_cpu_s (CPU of the relaxed solves
    and polishes). RRT-MC: its history is on the wall clock; on the CPU clock it is
    scaled by the run's CPU share (process CPU time / wall time), which assumes the
    share was steady over the run.
    """
    if clock == "wall":
        return common.number(row["solve_time_s"])
    if row["method"] == "nlp":
        return common.number(row.get("solve_cpu_s", ""))
    return common.number(row["solve_time_s"]) * common.number(row["cpu_share"])


def distance_at(runs: list[dict], budget_s: float, start_distance: float, clock: str = "wall") -> float:
    """Goal distance after `budget_s` from one instance's raw runs of one method (CSV rows).

    NLP: the highest-ranked run (strongest setting) whose time fits the budget.
    RRT: the last history row at or before the budget (best so far); on the CPU
    clock NaN beyond the end of a run that its budget stopped (not measured).
    Before anything fits: the start distance.
    """
    # A run cut by its budget says nothing about larger budgets (on the CPU clock its budget
    # is wall x share, below the cap); a run that reached the goal keeps its answer.
    if (runs[0]["method"] == "rrt" and clock != "wall" and runs[-1]["status"] != "reached"
            and budget_s > _clock_time(runs[-1], clock) * (1 + 1e-9)):
        return math.nan
    fitting = [r for r in runs if _clock_time(r, clock) <= budget_s]
    if not fitting:
        return start_distance
    return common.number(max(fitting, key=lambda r: int(r["rank"]))["goal_distance"])


def curves(raw_rows: list[dict], grid) -> list[dict]:
    """Per (clock, object, instance, method, budget): the goal distance after that budget."""
    out = []
    keys = list(dict.fromkeys((r["object"], r["instance"], r["method"]) for r in raw_rows))
    starts = {(r["object"], r["instance"]): common.number(r["start_distance"]) for r in raw_rows}
    clocks = ["wall"] + (["cpu"] if all(r.get("cpu_share", "") != "" for r in raw_rows)
                         and all(r.get("solve_cpu_s", "") != "" for r in raw_rows if r["method"] == "nlp") else [])
    for clock in clocks:
        for obj, instance, method in keys:
            runs = [r for r in raw_rows if (r["object"], r["instance"], r["method"]) == (obj, instance, method)]
            runs.sort(key=lambda r: int(r["rank"]))
            for budget in grid:
                out.append({"clock": clock, "object": obj, "instance": int(instance), "method": method,
                            "budget_s": float(budget),
                            "goal_distance": distance_at(runs, budget, starts[(obj, instance)], clock)})
    return out


def table_from_csv(csv_path, cap_s: float, epsilon_of: dict | None = None) -> tuple[list, list]:
    """(header, rows): median [IQR] goal distance per clock, object and method at the table budgets and the cap.

    A cell is over the instances measured at that budget (RRT-MC on the CPU clock
    stops where its run's CPU time ends); the count is in the cell when it is not all.
    """
    rows = common.read_results(csv_path)
    budgets = [b for b in TABLE_BUDGETS if b < cap_s] + [cap_s]
    header = ["clock", "object", "method", "starts"] + [f"d @ {b:g} s" for b in budgets] + [f"reached @ {cap_s:g} s"]
    table = []
    for clock in dict.fromkeys(r.get("clock", "wall") for r in rows):
        for obj in dict.fromkeys(r["object"] for r in rows):
            eps = (epsilon_of or {}).get(obj, 1e-4)
            for method in ("nlp", "rrt"):
                group = [r for r in rows if r.get("clock", "wall") == clock and r["object"] == obj
                         and r["method"] == method]
                if not group:
                    continue
                instances = len({r["instance"] for r in group})
                cells = []
                for b in budgets:
                    values = np.array([common.number(r["goal_distance"]) for r in group
                                       if math.isclose(common.number(r["budget_s"]), b, rel_tol=1e-6)])
                    measured = values[np.isfinite(values)]
                    q25, q50, q75 = common.quartiles(measured)
                    cell = f"{common.fmt(q50)} [{common.fmt(q25)}, {common.fmt(q75)}]" if measured.size else "n/a"
                    if 0 < measured.size < instances:
                        cell += f" ({measured.size})"
                    cells.append(cell)
                at_cap = np.array([common.number(r["goal_distance"]) for r in group
                                   if math.isclose(common.number(r["budget_s"]), cap_s, rel_tol=1e-6)])
                reached = int(np.sum(at_cap[np.isfinite(at_cap)] <= eps))
                table.append([clock, common.OBJECT_LABELS.get(obj, obj), "NLP" if method == "nlp" else "RRT-MC",
                              str(instances)] + cells + [f"{reached}/{instances}"])
    return header, table


def plot(csv_path, cap_s: float, epsilon: float):
    rows = common.read_results(csv_path)
    objects = list(dict.fromkeys(r["object"] for r in rows))
    clocks = list(dict.fromkeys(r.get("clock", "wall") for r in rows))
    figure, axes = common.new_figure(ncols=len(objects), nrows=len(clocks), height_in=3.2)
    colours = {"nlp": "tab:blue", "rrt": "tab:red"}
    for row_index, clock in enumerate(clocks):
        for axis, obj in zip(axes[row_index], objects):
            for method in ("nlp", "rrt"):
                group = [r for r in rows if r.get("clock", "wall") == clock and r["object"] == obj
                         and r["method"] == method]
                # Only budgets every run was measured at: a median over the few RRT-MC runs that got
                # more CPU time would be a different population.
                values = {}
                for r in group:
                    values.setdefault(common.number(r["budget_s"]), []).append(common.number(r["goal_distance"]))
                budgets = [b for b in sorted(values) if np.all(np.isfinite(values[b]))]
                stats = np.array([common.quartiles(values[b]) for b in budgets])
                if not len(stats):
                    continue
                label = "NLP (ours)" if method == "nlp" else "RRT-MC"
                axis.step(budgets, stats[:, 1], where="post", color=colours[method], label=f"{label} median")
                axis.fill_between(budgets, stats[:, 0], stats[:, 2], step="post", color=colours[method],
                                  alpha=0.25, label=f"{label} IQR")
            axis.axhline(epsilon, color="k", linestyle=":", linewidth=1, label=f"epsilon = {epsilon:g}")
            axis.set_xscale("log")
            axis.set_yscale("log")
            axis.set_xlim(0.01, cap_s)
            axis.set_xlabel("budget, wall-clock s" if clock == "wall"
                            else "budget, CPU s (RRT-MC: wall x its CPU share)")
            axis.set_title(f"{common.OBJECT_LABELS.get(obj, obj)} ({clock} clock)", fontsize=9)
            axis.grid(True, which="major", alpha=0.3)
        axes[row_index][0].set_ylabel("goal distance d")
    axes[0][-1].legend(fontsize=7, loc="lower left")
    figure.suptitle(f"Goal distance vs computational budget (median, IQR band over the starts); capped at "
                    f"{cap_s:g} s (paper: 160 s)", fontsize=10)
    return figure


def report(out_dir, settings: dict, workers: int) -> tuple[list, list, list, list, object]:
    """(header, rows, summary, notes, figure) from budget_runs.csv in out_dir; (re)writes budget.csv."""
    from drake_prepush.scenario import load_scenario

    out_dir = common.prepare_out_dir(out_dir)
    cap = float(settings["cap_s"])
    runs_path = out_dir / f"{NAME}_runs.csv"
    raw = common.read_results(runs_path)          # one row per run: an RRT-MC run's history in its HISTORY columns
    csv_path = common.write_csv(out_dir / f"{NAME}.csv", curves(history_rows(raw), budget_grid(cap)))
    epsilon_of = {obj: load_scenario(obj).problem.epsilon for obj in settings["objects"]}
    header, rows = table_from_csv(csv_path, cap, epsilon_of)
    nlp_default = [r for r in raw if r["method"] == "nlp" and r["setting"] == "default"]
    rrt_last = {}
    for r in raw:
        if r["method"] == "rrt":
            rrt_last[(r["object"], r["instance"])] = r
    summary = [f"NLP with its defaults: median solve time {np.median(common.numbers(nlp_default, 'solve_time_s')):.3g} s "
               f"wall ({np.median(common.numbers(nlp_default, 'solve_cpu_s')):.3g} s CPU), "
               f"{sum(r['reached'] == '1' for r in nlp_default)}/{len(nlp_default)} reached epsilon; "
               f"RRT-MC at the {cap:g} s cap: median {np.median([float(r['nodes']) for r in rrt_last.values()]):.0f} "
               f"nodes, {np.median([float(r['iterations']) for r in rrt_last.values()]):.0f} iterations per run, "
               f"{sum(r['reached'] == '1' for r in rrt_last.values())}/{len(rrt_last)} reached epsilon.",
               f"CPU share (process CPU time / wall time) during the runs, median: RRT-MC "
               f"{np.median([float(r['cpu_share']) for r in rrt_last.values()]):.2f}, NLP "
               f"{np.median(common.numbers(nlp_default, 'cpu_share')):.2f} of a core (the machine is shared)."]
    notes = [f"Budget capped at {cap:g} s (the paper's axis goes to 160 s); RRT-MC: one run per instance at "
             f"the cap, smaller budgets read off its anytime best-distance history.",
             "NLP budget = SNOPT major-iteration limit on the relaxed solve and the polish (1 .. 100, no restarts, "
             "then plan_nlp's defaults with restarts); d at budget b is that of the strongest run whose measured "
             "solve time is <= b (program build excluded, it is built once per object and reused).",
             "Before any run fits the budget the pad is at the start, so d = d(start, goal).",
             "wall rows: wall-clock budgets, as the paper, on a machine shared with other jobs; cpu rows: CPU-second "
             "budgets (NLP: the planner's own solve CPU time; RRT-MC: wall x the run's CPU share, n/a beyond the "
             "CPU time its run got, the count in brackets says how many runs reached that budget).",
             "Cells: median [25th, 75th percentile] of the goal distance over the starts.",
             "[P] Fig. 5: after 20 s the NLP's goal distance is about 1,000 (T, L) to 10,000 (square) times smaller "
             "than RRT-MC's, which is still 100 times higher after 140-160 s.",
             f"{workers} worker processes; raw runs in {NAME}_runs.csv, per-budget distances in {NAME}.csv."]
    figure = plot(csv_path, cap, min(epsilon_of.values()))
    return header, rows, summary, notes, figure


def run_budget(out_dir, quick: bool = False, workers: int = 2, seed: int = 0, *, backend: str = "auto",
               address: str | None = None, resume: bool = False, cap_s: float | None = None,
               starts: int | None = None, objects=None) -> common.ExperimentResult:
    """Runs the budget experiment: budget_runs.csv (the campaign's raw runs, one row per task), then
    budget.csv (the curves derived from it), budget.md/.png/.json."""
    run = common.start_run(NAME, out_dir, quick, workers, seed, backend, address, resume)
    settings = settings_for(quick, cap_s, starts)
    if objects:
        settings["objects"] = list(objects)
    cap = settings["cap_s"]
    if not cap > 0.01:
        raise common.InputError(f"cap_s = {cap}: expected a budget cap above 0.01 s")
    tasks = []
    runs = [(f"iterations={k}", k) for k in settings["iteration_limits"]] + [("default", None)]
    for obj, scenario, poses in common.object_starts(NAME, seed, settings["objects"], settings["starts"]):
        goal = scenario.problem.goal
        for index, start in enumerate(poses):
            instance = {"object": obj, "instance": index, "start": start.tolist(), "goal": goal.tolist(),
                        "seed": common.task_seed(seed, NAME, obj, index)}
            # RRT first: the long tasks start early.
            tasks.append({**instance, "method": "rrt", "setting": "history", "rank": 0, "cap_s": cap})
            tasks += [{**instance, "method": "nlp", "setting": setting, "rank": rank, "iterations": limit}
                      for rank, (setting, limit) in enumerate(runs)]
    run.campaign(_run_task, tasks, lambda t: common.task_key(t["object"], t["instance"], t["method"], t["setting"],
                                                             task=t),
                 settings, preload=("drake_prepush.nlp.relax", "drake_prepush.rrt"), csv_name=f"{NAME}_runs")
    return run.finish(report, settings)
