"""Speed that generalises (issue 17, item 4): the default planner on pairs drawn over the whole pad region,
timed against the README's main job in the same process; the protocol of scripts/bench_pairs.py.

Per object (default: square, T, L, C, U and zig-zag), `pairs` seeded (start, goal) pairs, both ends drawn
uniformly over the pad region with |theta| within the limit where the grasp holds
(`experiments.common.holding_starts`, seeded by task_seed(seed, "pairs", object)). Each pair is planned
by the default pipeline, `planners.plan("nlp", planners.problem(scenario, start, goal))` (no step count:
by route through the cover when the goal lies pieces away), and just before it the main job, the
default square problem (`prepush plan --scenario square`), is planned and timed too, so the two are
interleaved and share the machine's load. Times are CPU seconds of this process (time.process_time),
every restart, fallback, leg and program build included; before timing, each object's default problem
is planned once untimed (as the main job is), so the programs every run builds first are cached, as in
a long-running process. The main job's reference is the median of its timed runs.

For the first `long_pairs` pairs of each object, the same pair is also planned as one forced N-segment
plan at N = `long_steps` and at N = `short_steps` (`steps` given: no route), and their CPU ratio is
reported, with how many of the long plans' relaxed solves stopped at the iteration limit.

Targets of the issue: every pair that can be reached is; median CPU per object <= 1.5x the main job,
worst <= 5x; N = 30 <= 10x N = 3.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field

import numpy as np

from drake_prepush import planners
from drake_prepush.experiments.common import holding_starts, task_seed
from drake_prepush.scenario import load_scenario

PAIR_OBJECTS = ("square", "t_shape", "l_shape", "c_shape", "u_shape", "zigzag")
MAIN_JOB = "square"   # the README's main job: `prepush plan --scenario square`, its default problem


def draw_pairs(scenario, count: int, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """`count` seeded (start, goal) pairs, both ends uniform over the pad region where the grasp holds."""
    poses = holding_starts(scenario, task_seed(seed, "pairs", scenario.name), 2 * count)
    return [(poses[2 * k], poses[2 * k + 1]) for k in range(count)]


def timed(method: str, problem, **options) -> tuple[dict, float]:
    """(plan, CPU s of this process) of planners.plan(method, problem, **options)."""
    began = time.process_time()
    plan, _ = planners.plan(method, problem, **options)
    return plan, time.process_time() - began


@dataclass
class ObjectResult:
    """What one object's pairs gave: per pair CPU, reached, route legs; the long/short horizon runs."""

    name: str
    cpu_s: list = field(default_factory=list)
    reached: list = field(default_factory=list)
    legs: list = field(default_factory=list)          # legs of a routed plan, 0 for a direct one
    long_cpu_s: list = field(default_factory=list)
    short_cpu_s: list = field(default_factory=list)
    long_iteration_limit: int = 0                     # long-horizon relaxed solves stopped at the limit
    long_reached: list = field(default_factory=list)
    short_reached: list = field(default_factory=list)


def _say(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def run_pairs(objects=PAIR_OBJECTS, pairs: int = 4, seed: int = 0, long_pairs: int = 1, long_steps: int = 30,
              short_steps: int = 3, progress=_say) -> tuple[list, list]:
    """Runs the benchmark; returns (per-object results, the main job's CPU s per timed run).

    progress: called with one line per plan (default: stderr)."""
    square = load_scenario(MAIN_JOB)
    main_problem = planners.problem(square)
    timed("nlp", main_problem)   # untimed warm-up: its programs cached
    main_cpu, results, began = [], [], time.perf_counter()
    for name in objects:
        scenario = load_scenario(name)
        timed("nlp", planners.problem(scenario))   # untimed warm-up of this object's programs
        result = ObjectResult(name)
        for k, (start, goal) in enumerate(draw_pairs(scenario, pairs, seed)):
            main_plan, cpu = timed("nlp", main_problem)
            main_cpu.append(cpu)
            plan, cpu = timed("nlp", planners.problem(scenario, start, goal))
            legs = len([leg for leg in plan.get("route", {}).get("legs", []) if leg.get("joined")])
            result.cpu_s.append(cpu)
            result.reached.append(bool(plan["reached"]))
            result.legs.append(legs)
            progress(f"[{time.perf_counter() - began:6.0f} s] {name} pair {k + 1}/{pairs}: "
                     f"{'reached' if plan['reached'] else 'MISSED'} d = {plan['goal_distance']:.1e}, "
                     f"{plan['num_steps']} segments, {legs or 'no'} route legs, CPU {cpu:.2f} s "
                     f"(main job {main_cpu[-1]:.2f} s, reached {main_plan['reached']})")
            if k < long_pairs:
                _horizons(result, scenario, start, goal, long_steps, short_steps, progress, began)
        results.append(result)
    return results, main_cpu


def _horizons(result: ObjectResult, scenario, start, goal, long_steps, short_steps, progress, began) -> None:
    """The same pair as one forced plan at N = long_steps and at N = short_steps (CPU, reached)."""
    for steps, cpus, reached in ((short_steps, result.short_cpu_s, result.short_reached),
                                 (long_steps, result.long_cpu_s, result.long_reached)):
        plan, cpu = timed("nlp", planners.problem(scenario, start, goal, steps))
        cpus.append(cpu)
        reached.append(bool(plan["reached"]))
        if steps == long_steps and plan.get("relaxed_status") == "kIterationLimit":
            result.long_iteration_limit += 1
        progress(f"[{time.perf_counter() - began:6.0f} s] {result.name} forced N = {steps}: "
                 f"{'reached' if plan['reached'] else 'missed'}, relaxed {plan.get('relaxed_status')}, "
                 f"CPU {cpu:.2f} s")


HEADER = ("object", "reached", "routed", "median CPU s", "worst CPU s", "median/main", "worst/main",
          "N=30/N=3 CPU median (worst)", "N=30 iter-limit", "N=30 / N=3 reached")


def table(results: list, main_cpu: list, long_steps: int = 30, short_steps: int = 3) -> list[str]:
    """The printed table: one row per object, then the main job's reference line."""
    reference = float(np.median(main_cpu))
    header = [h.replace("N=30", f"N={long_steps}").replace("N=3 ", f"N={short_steps} ").replace(
        "/N=3", f"/N={short_steps}") for h in HEADER]
    rows = []
    for r in results:
        cpu = np.array(r.cpu_s)
        ratios = np.array(r.long_cpu_s) / np.array(r.short_cpu_s) if r.long_cpu_s else None
        ratio = f"{np.median(ratios):.1f}x ({ratios.max():.1f}x)" if ratios is not None else "n/a"
        rows.append([r.name, f"{sum(r.reached)}/{len(r.reached)}", f"{sum(1 for n in r.legs if n)}",
                     f"{np.median(cpu):.2f}", f"{cpu.max():.2f}", f"{np.median(cpu) / reference:.1f}x",
                     f"{cpu.max() / reference:.1f}x", ratio, f"{r.long_iteration_limit}/{len(r.long_cpu_s)}",
                     f"{sum(r.long_reached)}/{len(r.long_reached)} / {sum(r.short_reached)}/{len(r.short_reached)}"])
    widths = [max(len(str(row[i])) for row in [header, *rows]) for i in range(len(header))]
    lines = ["  ".join(str(cell).rjust(w) for cell, w in zip(row, widths)) for row in [header, *rows]]
    lines.append(f"main job ({MAIN_JOB} default problem): median CPU {reference:.3f} s over {len(main_cpu)} "
                 f"interleaved runs (min {min(main_cpu):.3f}, max {max(main_cpu):.3f})")
    return lines
