"""simulation ([P] Sec. VI-B): NLP and RRT-MC plans executed on the simulated Panda, success at 5e-4 and 6e-3.

The protocol of scripts/sim_eval.py (issue 6), through the simulation layer's
functions (drake_prepush.plan.executable_plan; drake_prepush.systems: build_station, Executor): for
each Table II object (sim_square, sim_t_shape, sim_l_shape) `pairs` seeded
start/goal pairs (geometry.sample_poses on the pad region, |theta| <= 0.2 rad,
pad centres at least 1 cm apart), each planned with the NLP (plan_nlp defaults
with the robustness margin FORCE_MARGIN on the pusher's edge forces, see
plan_pair) and with RRT-MC (10 s budget, step 0.01 m, goal bias 0.1), and every
plan that has segments executed in closed-loop mode at a 1 ms step without
Meshcat. Per run: the planner's own verdict (reached), the final goal distance
d = 0.9 ||dxz|| + 0.1 |dtheta| of the simulated in-grasp pose, the tracking
distance d(final, the plan's final state) and the real-time factor. A run whose
planner raised (e.g. a start where the grasp cannot hold the object) or whose
simulation diverged counts as a failure at both thresholds.
"""

from __future__ import annotations

import time

import numpy as np

from drake_prepush.experiments import common

NAME = "simulation"
THRESHOLDS = (5e-4, 6e-3)
THETA_LIMIT_RAD = 0.2
MIN_SEPARATION_M = 0.01
RRT_BUDGET_S = 10.0
# Each of the executed pusher's 4 friction-cone edge forces carries at least this fraction of their
# sum (formulation.Options.force_margin): the planned twist stays strictly inside the exact motion
# cone, so a few degrees of force error in the simulation do not make the object slide on the
# fixture or tip about a contact end. Chosen by scripts/sim_eval.py (README, simulation).
FORCE_MARGIN = 0.1


def pairs(scenario, count: int, seed: int, theta_limit: float = THETA_LIMIT_RAD,
          min_separation_m: float = MIN_SEPARATION_M) -> list:
    """Seeded (start, goal) pairs with pad centres at least `min_separation_m` apart."""
    from drake_prepush import geometry

    rng = np.random.default_rng(int(seed))
    chosen = []
    while len(chosen) < count:
        start, goal = geometry.sample_poses(scenario.pad_region, rng, 2, theta_limit)
        if np.hypot(*(start[:2] - goal[:2])) >= min_separation_m:
            chosen.append((start, goal))
    return chosen


def plan_pair(method: str, scenario, start, goal, seed: int, rrt_budget_s: float,
              force_margin: float = FORCE_MARGIN) -> dict:
    """A plan by the NLP (`method` "nlp") or RRT-MC with the evaluation's settings.

    NLP: planned with `force_margin` (formulation.Options.force_margin); while the plan does not
    reach the goal, planned again with half that margin, then with the paper's cone (margin 0), and
    the best plan is kept (reached first, then goal distance). The plan's "force_margin" says
    which margin it was planned with.
    """
    if method == "nlp":
        from drake_prepush.nlp import Options
        from drake_prepush.nlp import plan_nlp
        best = None
        # The margin shrinks every cone: a goal that needs a push near a cone's edge is reachable
        # only with a smaller margin, or none. Never worse than the plain plan.
        for margin in dict.fromkeys((force_margin, 0.5 * force_margin, 0.0)):
            plan = plan_nlp(scenario, start, goal, seed=seed, options=Options(force_margin=margin))[0]
            if best is None or (not plan["reached"], plan["goal_distance"]) < (not best["reached"], best["goal_distance"]):
                best = plan
            if best["reached"]:
                break
        return best
    from drake_prepush.rrt import plan_rrt
    return plan_rrt(scenario, start, goal, budget_s=rrt_budget_s, step=0.01, goal_bias=0.1, seed=seed)[0]


def execute(plan_dict: dict, where: str, mode: str = "closed", pads: str = "spheres") -> tuple:
    """Runs a plan dict on a fresh station: (parsed plan, result, tracking distance to the planned end).

    A run that fails (object dropped, solver trouble) returns the result kept in its error.
    """
    from drake_prepush.systems.execute import ExecutionConfig, Executor
    from drake_prepush.plan import executable_plan
    from drake_prepush.systems.station import SimulationError, StationConfig, build_station

    plan = executable_plan(plan_dict, where)
    executor = Executor(build_station(plan.scenario, StationConfig(pad_contact=pads)), ExecutionConfig(mode=mode))
    try:
        result = executor.run(plan)
    except SimulationError as error:
        # The run so far is kept in the error; it ends as a failure.
        result = error.result
    planned_final = plan.segments[-1].end_state if plan.segments else plan.start
    # A run that failed before its end may have no final state ([]).
    tracking = (plan.scenario.weights.goal_distance(result.final_state, planned_final)
                if result.final_state is not None and len(result.final_state) == 3 else float("nan"))
    return plan, result, tracking


PAD_MODELS = ("spheres", "hydroelastic")    # systems.station.StationConfig.pad_contact


def _simulate(plan_dict: dict, mode: str = "closed", pads: str = "spheres") -> dict:
    _, result, tracking = execute(plan_dict, "<experiment simulation>", mode, pads)
    return {"sim_goal_distance": result.goal_distance, "tracking_distance": tracking,
            "failure": result.failure or "", "sim_time_s": result.sim_time_s, "wall_time_s": result.wall_time_s,
            "realtime_factor": result.realtime_factor, "released_goal_distance": result.released_goal_distance}


def _task(task: dict) -> dict:
    """One planned pair simulated on one pad model: one CSV row. With several pad models each task
    plans its pair again: the NLP's seeded plan is the same every time; RRT-MC's, which stops on a
    wall-clock budget, can differ between them."""
    from drake_prepush.errors import PrepushError
    from drake_prepush.scenario import load_scenario

    scenario = load_scenario(task["object"])
    start, goal = np.array(task["start"]), np.array(task["goal"])
    row = {key: task[key] for key in ("object", "method", "pair", "start", "goal")}
    row.update({"reached": False, "planned_distance": "", "segments": "", "plan_time_s": "",
                "sim_goal_distance": "", "tracking_distance": "", "failure": "", "sim_time_s": "",
                "wall_time_s": "", "realtime_factor": "", "released_goal_distance": "", "plan_error": "",
                "pads": task["pads"]})
    began = time.perf_counter()
    try:
        plan = plan_pair(task["method"], scenario, start, goal, task["seed"], task["rrt_budget_s"],
                         task.get("force_margin", FORCE_MARGIN))
    except PrepushError as error:
        row["plan_error"] = str(error)
        return row
    row.update(reached=plan["reached"], planned_distance=plan["goal_distance"], segments=len(plan["segments"]),
               plan_time_s=time.perf_counter() - began)
    if not plan["segments"]:
        row["failure"] = "the plan has no segments"
        return row
    try:
        row.update(_simulate(plan, task.get("mode", "closed"), task["pads"]))
    except Exception as error:      # noqa: BLE001 - one broken run must not end the others
        # Recorded as a failed run with its message (counted as a failure at both thresholds).
        row["failure"] = f"{type(error).__name__}: {error}"
    return row


def _final_distances(group) -> np.ndarray:
    # A run without a simulated final distance (no plan, no segments, diverged) fails both thresholds.
    d = np.array([common.number(r["sim_goal_distance"]) for r in group], float)
    failed = np.array([r["failure"] != "" or r["plan_error"] != "" for r in group])
    return np.where(np.isfinite(d) & ~failed, d, np.inf)


def table_from_csv(csv_path) -> tuple[list, list]:
    rows = common.read_results(csv_path)
    header = ["object", "method", "runs", "planned reached", "success @ 5e-4", "success @ 6e-3",
              "median final d", "median tracking d", "median rtf"]
    pad_models = list(dict.fromkeys(r.get("pads") or "spheres" for r in rows))
    if len(pad_models) > 1:            # both pad models side by side: a column says which
        header.insert(2, "pads")
    table = []
    for obj, method, model in ((o, m, p) for o in dict.fromkeys(r["object"] for r in rows)
                               for m in ("nlp", "rrt") for p in pad_models):
        group = [r for r in rows if r["object"] == obj and r["method"] == method
                 and (r.get("pads") or "spheres") == model]
        if group:
            table.append(_table_row(obj, method, group, model if len(pad_models) > 1 else None))
    return header, table


def _table_row(obj: str, method: str, group: list, pads: str | None) -> list:
    d = _final_distances(group)
    track = common.numbers(group, "tracking_distance")
    rtf = common.numbers(group, "realtime_factor")
    n = len(group)
    return [common.OBJECT_LABELS.get(obj, obj), "NLP" if method == "nlp" else "RRT-MC",
            *([pads] if pads else []), str(n), f"{sum(r['reached'] == '1' for r in group)}/{n}",
            f"{int((d <= THRESHOLDS[0]).sum())}/{n}", f"{int((d <= THRESHOLDS[1]).sum())}/{n}",
            common.fmt(float(np.median(d))) if np.isfinite(np.median(d)) else "failed",
            common.fmt(common.quartiles(track)[1]), common.fmt(common.quartiles(rtf)[1], "f2")]


def plot(csv_path):
    rows = common.read_results(csv_path)
    objects = list(dict.fromkeys(r["object"] for r in rows))
    figure, axes = common.new_figure(ncols=2, width_in=5.2)
    colours = {"nlp": "tab:blue", "rrt": "tab:red"}
    for k, obj in enumerate(objects):
        for j, method in enumerate(("nlp", "rrt")):
            group = [r for r in rows if r["object"] == obj and r["method"] == method]
            if not group:
                continue
            d = _final_distances(group)
            x = k + (j - 0.5) * 0.3
            shown = np.where(np.isfinite(d), d, 1.0)        # failures drawn at d = 1 (top of the axis)
            axes[0][0].scatter(np.full(len(d), x) + np.linspace(-0.05, 0.05, len(d)), shown, color=colours[method],
                               marker="o", label=("NLP" if method == "nlp" else "RRT-MC") if k == 0 else None)
            for t, (threshold, hatch) in enumerate(zip(THRESHOLDS, ("", "//"))):
                axes[0][1].bar(k + (2 * j + t - 1.5) * 0.18, 100 * np.mean(d <= threshold), 0.17,
                               color=colours[method], alpha=0.5 if t == 0 else 0.9, hatch=hatch,
                               label=f"{'NLP' if method == 'nlp' else 'RRT-MC'} @ {threshold:g}" if k == 0 else None)
    for threshold in THRESHOLDS:
        axes[0][0].axhline(threshold, color="k", linestyle=":", linewidth=1)
    labels = [common.OBJECT_LABELS.get(o, o) for o in objects]
    for axis in axes[0]:
        axis.set_xticks(range(len(objects)))
        axis.set_xticklabels(labels)
    axes[0][0].set_yscale("log")
    axes[0][0].set_ylabel("final goal distance d (failures at 1)")
    axes[0][0].legend(fontsize=8)
    axes[0][1].set_ylabel("success (%)")
    axes[0][1].set_ylim(0, 125)        # room above 100% for the legend
    axes[0][1].set_yticks(range(0, 101, 20))
    axes[0][1].legend(fontsize=7, ncol=4, loc="upper center")
    figure.suptitle("Simulated Panda execution (Drake, closed loop): final goal distance and success", fontsize=10)
    return figure



def report(out_dir, settings: dict, workers: int = 2) -> tuple:
    """(header, rows, summary, notes, figure) from NAME.csv in out_dir: what run_simulation writes, and what
    scripts/make_experiments_md.py regenerates from a finished run."""
    csv_path, header, table, csv_rows = common.report_inputs(out_dir, NAME, table_from_csv)
    summary = []
    pad_models = list(dict.fromkeys(r.get("pads") or "spheres" for r in csv_rows))
    for method, model in ((m, p) for m in settings["methods"] for p in pad_models):
        group = [r for r in csv_rows if r["method"] == method and (r.get("pads") or "spheres") == model]
        d = _final_distances(group)
        pads = f" ({model} pads)" if len(pad_models) > 1 else ""
        line = (f"{'NLP' if method == 'nlp' else 'RRT-MC'}{pads}, all objects: success {int((d <= 5e-4).sum())}/{len(d)} "
                f"at 5e-4 and {int((d <= 6e-3).sum())}/{len(d)} at 6e-3 "
                f"({sum(r['plan_error'] != '' for r in group)} without a plan, "
                f"{sum(r['failure'] != '' for r in group)} failed simulations).")
        if csv_rows and "released_goal_distance" in csv_rows[0]:
            released = common.numbers(group, "released_goal_distance")
            line += f" After the retract: {int((released <= 5e-4).sum())}/{len(d)} at 5e-4."
        summary.append(line)
    from drake_prepush.systems.execute import ExecutionConfig
    _EXECUTION = ExecutionConfig()
    notes = ["Paper (MuJoCo): NLP 100% at 5e-4 and 6e-3, RRT-MC 0% and 100%.",
             f"RRT-MC budget {settings['rrt_budget_s']:g} s per plan; the executor (closed mode) re-measures the "
             f"in-grasp pose at segment ends and adds up to {_EXECUTION.corrections.count} short corrective pushes, "
             f"each aiming at {_EXECUTION.corrections.gain:g} of the measured error (drake_prepush.systems.execute).",
             f"rtf: simulated time / wall time on the shared machine, {workers} simulation(s) at a time."]
    return header, table, summary, notes, plot(csv_path)


def settings_for(quick: bool, objects=None, pairs_per_object=None, methods=("nlp", "rrt"), rrt_budget_s=None,
                 force_margin=None, pads=("spheres",), mode="closed", theta_limit_rad=None,
                 min_separation_m=None) -> dict:
    """The run's settings: the defaults of the full (or quick) run, with the given overrides."""
    from drake_prepush.errors import InputError

    for model in pads:
        if model not in PAD_MODELS:
            raise InputError(f"pads {model!r}: expected {' and/or '.join(PAD_MODELS)}")
    if mode not in ("closed", "open"):
        raise InputError(f"mode {mode!r}: expected closed or open")
    if force_margin is not None and not 0.0 <= force_margin < 0.25:
        raise InputError(f"force margin {force_margin!r}: expected a fraction in [0, 0.25)")
    return {"objects": list(objects or (["sim_square"] if quick else common.SIM_OBJECTS)),
            "pairs": pairs_per_object or (1 if quick else 5), "methods": list(methods),
            "rrt_budget_s": float(rrt_budget_s or (2.0 if quick else RRT_BUDGET_S)),
            "force_margin": float(FORCE_MARGIN if force_margin is None else force_margin),
            "theta_limit_rad": float(THETA_LIMIT_RAD if theta_limit_rad is None else theta_limit_rad),
            "min_separation_m": float(MIN_SEPARATION_M if min_separation_m is None else min_separation_m),
            "mode": mode, "pads": list(pads)}


def run_simulation(out_dir, quick: bool = False, workers: int = 2, seed: int = 0, *, backend: str = "auto",
                   address: str | None = None, resume: bool = False, pairs_per_object: int | None = None,
                   objects=None, methods=("nlp", "rrt"), rrt_budget_s: float | None = None,
                   force_margin: float | None = None, pads=("spheres",), mode: str = "closed",
                   theta_limit_rad: float | None = None,
                   min_separation_m: float | None = None) -> common.ExperimentResult:
    """pads: pad contact models, each plan simulated on every one (scripts/sim_eval.py's comparison)."""
    from drake_prepush.scenario import load_scenario

    run = common.start_run(NAME, out_dir, quick, workers, seed, backend, address, resume)
    settings = settings_for(quick, objects, pairs_per_object, methods, rrt_budget_s, force_margin, pads, mode,
                            theta_limit_rad, min_separation_m)
    chosen = {obj: pairs(load_scenario(obj), settings["pairs"], common.task_seed(seed, NAME, obj),
                         settings["theta_limit_rad"], settings["min_separation_m"])
              for obj in settings["objects"]}
    tasks = []
    # Pair-major order: an interrupted run (its CSV is reported as PARTIAL) still covers every object and method.
    for index in range(settings["pairs"]):
        for obj in settings["objects"]:
            start, goal = chosen[obj][index]
            for method in settings["methods"]:
                tasks += [{"object": obj, "method": method, "pair": index, "start": start.tolist(),
                           "goal": goal.tolist(), "seed": common.task_seed(seed, NAME, obj, index),
                           "rrt_budget_s": settings["rrt_budget_s"], "force_margin": settings["force_margin"],
                           "pads": model, "mode": settings["mode"]} for model in settings["pads"]]
    run.campaign(_task, tasks, lambda t: common.task_key(t["object"], t["method"], t["pair"], t["pads"], task=t),
                 settings, preload=("drake_prepush.nlp.relax", "drake_prepush.rrt", "drake_prepush.systems.execute",
                                    "drake_prepush.plan", "drake_prepush.systems.station"))
    return run.finish(report, settings)
