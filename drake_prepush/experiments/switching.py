"""switching ([P] Fig. 6): pusher-switch reduction by the KL cost against the pusher friction mu.

For each pusher friction mu in [0.2, 1.0] (every pusher of the scenario set to
mu; contacts, grasp and goal unchanged), each object and `starts` seeded starts
where the grasp holds, the NLP plans twice from the same start to the
scenario's fixed goal: with the paper's lambda_kl = 0.1 and with lambda_kl = 0
(every other weight the paper's). The switches of a plan are the pusher
changes along its rounded (executed) segment sequence. Over the instances of
one mu,

    Delta    = total switches without the KL cost,
    Delta_kl = total switches with it,
    Q        = 100 (Delta - Delta_kl) / Delta   (% fewer switches with KL; undefined when Delta = 0).

[P] uses N = 3, where a plan has at most 2 switches; `steps=(3, 10)` repeats
it at N = 10, where there is room for more (not in the default full run: on
this shared machine it did not fit the session). The same starts serve every
mu, so the curve is paired across mu.
"""

from __future__ import annotations

import time

import numpy as np

from drake_prepush.experiments import common
from drake_prepush.plan import switch_count

NAME = "switching"
MU_GRID = tuple(np.round(np.linspace(0.2, 1.0, 9), 2))
QUICK_MU_GRID = (0.4, 1.0)
LAMBDA_KL = 0.1


def _task(task: dict) -> dict:
    from drake_prepush.scenario import load_scenario
    from drake_prepush.nlp import SolveError, plan_nlp

    base = load_scenario(task["object"])
    scenario = common.with_weights(common.with_pusher_friction(base, task["mu"]), lambda_kl=task["lambda_kl"])
    start, goal = np.array(task["start"]), np.array(task["goal"])
    row = {key: task[key] for key in ("object", "N", "mu", "lambda_kl", "instance")}
    began = time.perf_counter()
    try:
        # The paper's pipeline (Eq. 10 rounding, one polish): the default search polishes other
        # sequences (single-pusher ones among them) when the rounding misses, which would hide the
        # KL term's effect on the relaxed solution.
        plan, _ = plan_nlp(scenario, start, goal, steps=task["N"], seed=task["seed"], pipeline="paper")
    except SolveError as error:
        row.update(switches="", pushers="", goal_distance="", reached=False, solve_time_s=time.perf_counter() - began,
                   status=str(error))
        return row
    pushers = common.plan_pushers(plan)
    row.update(switches=switch_count(pushers), pushers=pushers, goal_distance=plan["goal_distance"],
               reached=plan["reached"], solve_time_s=plan["solve_time_s"], status=plan["status"])
    return row


def q_metric(delta: float, delta_kl: float) -> float:
    """Q = 100 (Delta - Delta_kl) / Delta, NaN when Delta = 0 (no switch to reduce)."""
    return 100.0 * (delta - delta_kl) / delta if delta > 0 else float("nan")


def totals(rows: list[dict], obj=None, N=None, mu=None) -> tuple[int, int, int, int]:
    """(Delta, Delta_kl, paired instances, instances failed) over CSV rows matching the filters.

    Only instances where both solves returned a plan count, so Delta and Delta_kl
    are sums over the same starts.
    """
    def matches(r):
        return ((obj is None or r["object"] == obj) and (N is None or int(r["N"]) == N)
                and (mu is None or abs(float(r["mu"]) - mu) < 1e-9))

    by_key: dict = {}
    for r in rows:
        if matches(r):
            by_key.setdefault((r["object"], r["N"], r["mu"], r["instance"]), {})[float(r["lambda_kl"]) > 0] = r
    delta = delta_kl = paired = failed = 0
    for pair in by_key.values():
        if len(pair) == 2 and pair[True]["switches"] != "" and pair[False]["switches"] != "":
            delta += int(pair[False]["switches"])
            delta_kl += int(pair[True]["switches"])
            paired += 1
        else:
            failed += 1
    return delta, delta_kl, paired, failed


def pair_switches(rows: list[dict], obj=None, N=None, mu=None) -> np.ndarray:
    """(k, 2) switches (without KL, with KL) of the paired instances matching the filters."""
    by_key: dict = {}
    for r in rows:
        if ((obj is None or r["object"] == obj) and (N is None or int(r["N"]) == N)
                and (mu is None or abs(float(r["mu"]) - mu) < 1e-9)):
            by_key.setdefault((r["object"], r["N"], r["mu"], r["instance"]), {})[float(r["lambda_kl"]) > 0] = r
    pairs = [(int(p[False]["switches"]), int(p[True]["switches"])) for p in by_key.values()
             if len(p) == 2 and p[True]["switches"] != "" and p[False]["switches"] != ""]
    return np.array(pairs, dtype=float).reshape(-1, 2)


def q_interval(pairs: np.ndarray, resamples: int = 2000, seed: int = 0) -> tuple[float, float]:
    """95% bootstrap interval of Q over paired instances (resampled with replacement, seeded)."""
    if len(pairs) == 0 or pairs[:, 0].sum() == 0:
        return float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, len(pairs), size=(resamples, len(pairs)))
    delta, delta_kl = pairs[picks, 0].sum(axis=1), pairs[picks, 1].sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        q = np.where(delta > 0, 100.0 * (delta - delta_kl) / np.maximum(delta, 1), np.nan)
    low, high = np.nanpercentile(q, [2.5, 97.5])
    return float(low), float(high)


def table_from_csv(csv_path) -> tuple[list, list]:
    rows = common.read_results(csv_path)
    objects = list(dict.fromkeys(r["object"] for r in rows))
    header = ["N", "mu"] + [f"{common.OBJECT_LABELS.get(o, o)} Delta / Delta_kl" for o in objects] + \
             ["all: Delta", "all: Delta_kl", "all: Q (%)", "Q 95% CI (bootstrap)", "pairs"]
    table = []
    for N in sorted({int(r["N"]) for r in rows}):
        for mu in sorted({float(r["mu"]) for r in rows}):
            cells = []
            for obj in objects:
                d, dk, _, _ = totals(rows, obj, N, mu)
                cells.append(f"{d} / {dk}")
            d, dk, paired, failed = totals(rows, None, N, mu)
            low, high = q_interval(pair_switches(rows, None, N, mu))
            table.append([str(N), f"{mu:.1f}"] + cells + [str(d), str(dk), common.fmt(q_metric(d, dk), "f1"),
                                                           f"[{common.fmt(low, 'f1')}, {common.fmt(high, 'f1')}]",
                                                           f"{paired}" + (f" ({failed} failed)" if failed else "")])
    return header, table


def plot(csv_path):
    rows = common.read_results(csv_path)
    objects = list(dict.fromkeys(r["object"] for r in rows))
    steps = sorted({int(r["N"]) for r in rows})
    mus = sorted({float(r["mu"]) for r in rows})
    figure, axes = common.new_figure(ncols=2, width_in=5.2)
    for N, style in zip(steps, ("-", "--", ":")):
        for k, obj in enumerate(objects):
            q = [q_metric(*totals(rows, obj, N, mu)[:2]) for mu in mus]
            axes[0][0].plot(mus, q, style, marker="o", color=f"C{k}", alpha=0.6,
                            label=f"{common.OBJECT_LABELS.get(obj, obj)}, N = {N}")
        q_all = np.array([q_metric(*totals(rows, None, N, mu)[:2]) for mu in mus])
        band = np.array([q_interval(pair_switches(rows, None, N, mu)) for mu in mus])
        axes[0][0].plot(mus, q_all, style, marker="s", color="k", linewidth=2, label=f"all objects, N = {N}")
        axes[0][0].fill_between(mus, band[:, 0], band[:, 1], color="k", alpha=0.12,
                                label=f"all objects, 95% bootstrap CI")
        for lam, colour in ((False, "tab:red"), (True, "tab:blue")):
            per_plan = []
            for mu in mus:
                d, dk, paired, _ = totals(rows, None, N, mu)
                per_plan.append((dk if lam else d) / paired if paired else np.nan)
            axes[0][1].plot(mus, per_plan, style, marker="o", color=colour,
                            label=f"{'with' if lam else 'without'} KL, N = {N}")
    axes[0][0].axhline(0, color="grey", linewidth=0.8)
    axes[0][0].set_xlabel("pusher friction mu")
    axes[0][0].set_ylabel("Q = 100 (Delta - Delta_kl) / Delta  (%)")
    axes[0][0].legend(fontsize=6, ncol=2)
    axes[0][1].set_xlabel("pusher friction mu")
    axes[0][1].set_ylabel("switches per plan (mean over all objects)")
    axes[0][1].legend(fontsize=7)
    figure.suptitle(f"Switch reduction by the KL cost (lambda_kl = {LAMBDA_KL}) vs pusher friction", fontsize=10)
    return figure



def report(out_dir, settings: dict, workers: int = 2) -> tuple:
    """(header, rows, summary, notes, figure) from NAME.csv in out_dir: what run_switching writes, and what
    scripts/make_experiments_md.py regenerates from a finished run."""
    csv_path, header, table, csv_rows = common.report_inputs(out_dir, NAME, table_from_csv)
    summary = []
    for N in settings["N"]:
        d, dk, paired, _ = totals(csv_rows, None, N, None)
        low, high = q_interval(pair_switches(csv_rows, None, N, None))
        summary.append(f"N = {N}, all mu and objects: Delta = {d}, Delta_kl = {dk}, Q = {common.fmt(q_metric(d, dk), 'f1')}% "
                       f"(95% bootstrap CI [{common.fmt(low, 'f1')}, {common.fmt(high, 'f1')}]) "
                       f"over {paired} paired instances; plans reached: "
                       f"{sum(r['reached'] == '1' for r in csv_rows if int(r['N']) == N)}/"
                       f"{sum(1 for r in csv_rows if int(r['N']) == N)}.")
    notes = ["Switches counted on the rounded, executed pusher sequence; every plan counts, reached or not "
             "(the CSV has the reached flag).",
             "Delta without the KL cost (lambda_kl = 0), Delta_kl with lambda_kl = 0.1; Q is n/a where Delta = 0.",
             "Pusher friction mu applies to every pusher; the paper's Fig. 6 reports about 15% at mu = 0.4, falling "
             "toward 0 as mu grows.",
             "CI: percentile interval of Q over 2000 seeded bootstrap resamples of the paired instances.",
             "plan_nlp's paper pipeline (pipeline='paper': Eq. 10 rounding and one polish); the default search "
             "polishes other sequences, single-pusher ones among them, whenever the Eq. 10 rounding misses, with "
             "or without the KL cost."]
    return header, table, summary, notes, plot(csv_path)


def run_switching(out_dir, quick: bool = False, workers: int = 2, seed: int = 0, *, backend: str = "auto",
                  address: str | None = None, resume: bool = False, starts: int | None = None, objects=None,
                  mus=None, steps=None) -> common.ExperimentResult:
    run = common.start_run(NAME, out_dir, quick, workers, seed, backend, address, resume)
    settings = {"objects": list(objects or common.OBJECTS), "starts": starts or (1 if quick else 10),
                "mu": [float(m) for m in (mus or (QUICK_MU_GRID if quick else MU_GRID))],
                "N": list(steps or (3,)), "lambda_kl": [0.0, LAMBDA_KL]}
    tasks = []
    for obj, scenario, poses in common.object_starts(NAME, seed, settings["objects"], settings["starts"]):
        for N in settings["N"]:
            for mu in settings["mu"]:
                for index, start in enumerate(poses):
                    for lam in settings["lambda_kl"]:
                        tasks.append({"object": obj, "N": N, "mu": mu, "lambda_kl": lam, "instance": index,
                                      "start": start.tolist(), "goal": scenario.problem.goal.tolist(),
                                      "seed": common.task_seed(seed, NAME, obj, index)})
    run.campaign(_task, tasks, lambda t: common.task_key(t["object"], t["N"], t["mu"], t["lambda_kl"], t["instance"],
                                                         task=t), settings, preload=("drake_prepush.nlp.relax",))
    return run.finish(report, settings)
