"""Execute a plan on the simulated Panda (Drake) and compare the achieved in-grasp pose with the plan.

The plan is checked first, as `prepush check` does: a plan that fails a check is refused (exit 2)
unless --force, which simulates it and reports the failures on stderr, in the log and at the end.
The station (Panda, object, one fixture slab per pusher) is built from the plan's scenario, or from
--scenario; a plan made for another scenario is refused. Per segment the command prints the planned
and achieved in-grasp state (pad centre x, z in m in the object frame, relative angle theta in rad),
then the final goal distance d = 0.9 ||dxz|| + 0.1 |dtheta| and success at eps = 5e-4 and 6e-3. A push
during which the object turned in the world by more than 0.05 rad (it should stay still on the face; on a
pusher that touches it at a single point it can pivot) says so, and a note names those pushers.
"Final" is the end of the plan: after the last push, the arm relaxed, the object still on the last
face. The state after the retract is printed too (it includes the grasp's creep under gravity,
an artefact of the simulator's regularised friction).

A log of the run (per-segment report, in-grasp pose and object pose every 20 ms) is written to --log
(default: PLAN.simlog.json next to the plan), also when the run fails; --plot draws it against the plan.

While it runs, one line per phase goes to stderr (settle, transfer, approach, push k/N, retract,
finish, final hold) with the simulated time, the wall time spent simulating and the real-time
factor so far; a summary line ends the run. With --meshcat the view keeps serving after the run
until Ctrl-C; --record alone serves nothing to look at and prints no URL.

--mode replan re-plans the remainder with the NLP from the measured pose after each push and when the
pose leaves a tube around the push (drake_prepush.systems.replan); one line per re-plan is printed
(simulated time, trigger, measured pose, the pusher sequence before and after, planning time, outcome)
and the run log holds them under "replans". The simulated clock waits for the planner: the planning
time is reported apart. --perturb builds the station from a perturbed copy of the scenario
(drake_prepush.systems.perturbation) while the plan, the corrections and the re-plans keep the nominal one.

Exit codes: 0 success at eps = 6e-3; 1 the run ended but missed it or the simulation diverged
(the object dropped out of the grasp); 2 bad input, or a plan that prepush check rejects (without --force).

Examples:
  prepush simulate plan.json --record run.html
  prepush simulate plan.json --plot run.png
  prepush simulate plan.json --mode replan --perturb friction=0.7,mass=1.2,com=0.003,0
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from drake_prepush.errors import InputError


def add_arguments(parser) -> None:
    parser.add_argument("plan", metavar="PLAN.json", help="a plan file (schema drake_prepush.plan/1)")
    parser.add_argument("--scenario", help="build the station from this scenario (name or YAML) "
                        "instead of the plan's; the plan must match it")
    parser.add_argument("--meshcat", action="store_true",
                        help="serve a live Meshcat view, print its URL, keep serving after the run until Ctrl-C")
    parser.add_argument("--plot", metavar="RUN.png",
                        help="draw the run against the plan: the planned and achieved pad paths, theta and the "
                             "object's turn in the world over time (also when the run fails)")
    parser.add_argument("--record", metavar="OUT.html",
                        help="write a self-contained HTML animation of the run (plays with no server)")
    parser.add_argument("--realtime", type=float, default=0.0, metavar="R",
                        help="target real-time rate (default 0: as fast as possible)")
    parser.add_argument("--mode", choices=("closed", "open", "replan"), default="closed",
                        help="closed: aim each push at the plan's end state from the measured pose and "
                             "correct the shortfall (default); open: replay twist * duration; replan: closed, "
                             "and re-plan the remainder (NLP) from the measured pose after each push and when "
                             "the pose leaves a tube around the push")
    parser.add_argument("--perturb", type=_perturbation, metavar="KEY=V,...",
                        help="simulate a world that differs from the plan's scenario (the planner's and the "
                             "controller's model stays nominal): factors friction (pushers), finger (pad "
                             "friction), force (pinch), mass, pad (pad radius), and com=X,Z (m), e.g. "
                             "friction=0.7,mass=1.2,com=0.003,0")
    parser.add_argument("--replan-budget", type=float, default=None, metavar="S",
                        help="replan mode: wall-time budget per re-plan in s (default 10); a slower plan "
                             "is discarded and the remaining plan kept")
    parser.add_argument("--time-step", type=float, default=1e-3, metavar="S",
                        help="plant time step in s (default 1e-3)")
    parser.add_argument("--pads", choices=("spheres", "hydroelastic"), default="spheres",
                        help="pad contact model: a ring of 24 point contacts per pad at radius e r (default) "
                             "or compliant-hydroelastic discs (about 1.5x slower, somewhat more creep)")
    parser.add_argument("--log", metavar="LOG.json", help="where to write the run log")
    parser.add_argument("--force", action="store_true",
                        help="simulate a plan that `prepush check` rejects (the failures are reported)")


def _perturbation(text: str):
    """--perturb's type: a WorldPerturbation, or argparse's one-line error (exit code 2)."""
    import argparse

    from drake_prepush.errors import PrepushError
    from drake_prepush.systems.perturbation import parse_perturbation
    try:
        return parse_perturbation(text)
    except PrepushError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


class Progress:
    """Prints a line on stderr when the executor enters a new phase (Executor.on_phase)."""

    def __init__(self, executor, segment_count: int, stream=None):
        self.executor, self.count = executor, segment_count
        self.stream = stream or sys.stderr
        self.last = None

    def label(self, phase: str) -> str | None:
        """The line's label for an executor phase; None for the phases not reported (relax, corrections
        of a push)."""
        import re

        push = re.fullmatch(r"push (\d+) \((.+)\)", phase)
        if push:
            number = int(push.group(1)) + 1
            # After a re-plan (replan mode) the plan's segment count no longer counts the pushes.
            of = "" if getattr(self.executor, "replans", None) else f"/{self.count}"
            return f"push {number}{of} ({push.group(2)})"
        finish = re.fullmatch(r"finish \((.+)\) correction \d+", phase)
        if finish:
            return f"finish on {finish.group(1)}"
        if phase.startswith(("settle", "transfer", "approach", "retract", "final hold", "replan")):
            return phase
        return None

    def __call__(self, phase: str, sim_time_s: float) -> None:
        label = self.label(phase)
        if label is None or label == self.last:
            return
        self.last = label
        wall = self.executor.wall_s
        rate = f"{sim_time_s / wall:.2f}x real time" if wall > 0 else "starting"
        print(f"  sim {sim_time_s:6.2f} s, wall {wall:6.1f} s ({rate}): {label}", file=self.stream, flush=True)


def checked_plan(args):
    """The plan after `prepush check`'s checks: a PlanError naming the first failure, unless --force
    (then the failures are printed on stderr and returned). Returns (ExecutablePlan, failures)."""
    from drake_prepush.files import clip
    from drake_prepush.plan import PlanError, check_plan, executable_plan, load_plan

    raw = load_plan(args.plan)
    failures = check_plan(raw).failures
    if failures and not args.force:
        raise PlanError(f"{args.plan}: prepush check rejects this plan ({len(failures)} failing check(s); the "
                        f"first: {clip(failures[0], 300)}); see `prepush check`, or pass --force to simulate it anyway")
    for failure in failures:
        print(f"warning: --force: simulating a plan that prepush check rejects: {clip(failure, 300)}",
              file=sys.stderr)
    return executable_plan(raw, str(args.plan)), failures


def _execution_config(args):
    """The executor's settings from the options (--replan-budget only in replan mode)."""
    from dataclasses import replace

    from drake_prepush.systems.execute import ExecutionConfig
    from drake_prepush.systems.replan import Replanning
    if args.replan_budget is not None:
        if args.mode != "replan":
            raise InputError(f"--replan-budget {args.replan_budget}: only with --mode replan")
        if not 0 < args.replan_budget <= 3600:
            raise InputError(f"--replan-budget {args.replan_budget}: expected seconds in (0, 3600]")
    replanning = Replanning() if args.replan_budget is None else replace(Replanning(), budget_s=args.replan_budget)
    return ExecutionConfig(mode=args.mode, realtime_rate=args.realtime, replanning=replanning)


def _fmt(state) -> str:
    return f"({state[0] * 1e3:+7.2f} mm, {state[1] * 1e3:+7.2f} mm, {state[2]:+.4f} rad)"


def _checked_outputs(args) -> Path:
    """Every output path checked before the (long) simulation, so a bad path cannot lose the run.
    Returns the log's path."""
    from drake_prepush import files

    log_path = Path(args.log) if args.log is not None else Path(args.plan).with_suffix(".simlog.json")
    files.check_distinct({"the plan": args.plan, "--log": log_path, "--record": args.record, "--plot": args.plot,
                          "--scenario": args.scenario if str(args.scenario).endswith((".yaml", ".yml")) else None})
    if args.log is not None:
        files.check_writable(args.log, "--log")
    else:
        files.check_writable(log_path, "the run log (--log)")
    if args.record is not None:
        files.check_writable(args.record, "--record", (".html",))
    if args.plot is not None:
        files.check_writable(args.plot, "--plot", files.PLOT_SUFFIXES)
    return log_path


def _warn_before_the_run(plan, scenario) -> None:
    """Warnings on stderr about what the run will likely show: a segment whose straight pad path leaves
    the pad region, pushes on faces that touch the object at a single point."""
    import numpy as np

    from drake_prepush.plan import segments_leaving_region

    for index in segments_leaving_region(plan.scenario, plan.states):
        print(f"warning: segment {index}'s straight path from {_fmt(plan.segments[index].start_state)} to "
              f"{_fmt(plan.segments[index].end_state)} leaves the pad region: the pads will leave the "
              f"object on the way (the plan's states are on it, its path is not)", file=sys.stderr)
    points = sorted({scenario.pushers[segment.pusher].name for segment in plan.segments
                     if scenario.pushers[segment.pusher].touches_at_a_point and np.any(segment.twist)})
    if points:
        print(f"warning: {', '.join(points)} touch{'es' if len(points) == 1 else ''} the object at a single point: "
              f"on such a face the object can turn about its contact instead of holding still, so the pushes "
              f"there are fragile (the run reports each push's turn; README, Known limits)", file=sys.stderr)


def run(args) -> int:
    from drake_prepush import files
    from drake_prepush.systems.execute import Executor
    from drake_prepush.plan import check_plan_matches, station_scenario_for
    from drake_prepush.systems.station import SimulationError, StationConfig, build_station, frame_camera

    if not (args.realtime == 0 or 0.01 <= args.realtime <= 1000):
        raise InputError(f"--realtime {args.realtime}: expected 0 (as fast as possible) or a rate in [0.01, 1000]")
    if not 1e-4 <= args.time_step <= 5e-3:
        raise InputError(f"--time-step {args.time_step}: expected a step in [1e-4, 5e-3] s")
    plan, forced = checked_plan(args)    # prepush check first: a failing plan is refused unless --force
    scenario = station_scenario_for(plan, args.scenario)
    check_plan_matches(plan, scenario)
    log_path = _checked_outputs(args)
    _warn_before_the_run(plan, scenario)

    meshcat = None
    if args.meshcat or args.record:
        from drake_prepush.commands.view import start_meshcat
        meshcat = start_meshcat(None, quiet=True)      # no "listening" line: the URL is printed once, here
        if args.meshcat:
            print(f"meshcat: {meshcat.web_url()}", flush=True)
    world = args.perturb.perturbed(scenario) if args.perturb is not None else scenario
    station = build_station(world, StationConfig(time_step_s=args.time_step, pad_contact=args.pads), meshcat=meshcat)
    if meshcat is not None:
        frame_camera(meshcat, station)
    executor = Executor(station, _execution_config(args), model=scenario)
    executor.on_phase = Progress(executor, len(plan.segments))
    if station.visualizer is not None and args.record:
        station.visualizer.StartRecording(False)
    world_label = "" if args.perturb is None else f", perturbed world {args.perturb.label()}"
    print(f"simulating {len(plan.segments)} segment(s) of {args.plan} on {scenario.name} "
          f"({args.mode} {'loop' if args.mode != 'replan' else 'mode'}, {args.time_step * 1e3:g} ms step"
          f"{world_label})", flush=True)
    failure = None
    try:
        result = executor.run(plan)
    except SimulationError as error:
        failure = error
        result = error.result
    finally:
        if station.visualizer is not None and args.record:
            station.visualizer.StopRecording()
            station.visualizer.PublishRecording()
            files.write_atomic(args.record, meshcat.StaticHtml(), "--record")
            print(f"recording: {args.record}")
    log = result.to_dict()
    if forced:
        log["forced_past_check"] = forced     # --force: the failures prepush check reported
    files.write_atomic(log_path, json.dumps(log, indent=1), "--log")
    print(f"log: {log_path}")
    if args.plot is not None:
        from drake_prepush.views import plot_run
        with files.atomic_output(args.plot, "--plot") as temporary:
            plot_run(scenario, log, temporary)
        print(f"wrote {args.plot}")
    code = _report(result, failure)
    if forced:
        print(f"prepush simulate: --force: the plan fails {len(forced)} check(s) of prepush check; this run "
              "does not validate it", file=sys.stderr)
    if args.meshcat:
        from drake_prepush.commands.view import serve_until_interrupted
        print("meshcat: the run has finished; the view stays open", file=sys.stderr)
        serve_until_interrupted(meshcat, "the run", stream=sys.stderr)
    return code


def _report(result, failure) -> int:
    """Prints the per-segment report and the outcome (stdout) and a summary line (stderr); the exit code."""
    from drake_prepush.systems.execute import SUCCESS_THRESHOLDS
    from drake_prepush.systems.report import TURN_NOTICE_RAD

    def turned(turn_rad: float) -> bool:
        return turn_rad > TURN_NOTICE_RAD

    turns = {}   # pusher name -> the largest turn of the object worth a word during a push on it
    for report in result.segments:
        turn = report.object_turn_rad
        if turned(turn):
            turns[report.pusher] = max(turns.get(report.pusher, 0.0), turn)
        print(f"segment {report.index} ({report.pusher}): planned {_fmt(report.planned_end)} "
              f"achieved {_fmt(report.achieved_end)}  d = {report.deviation:.2e}"
              f"{f'  ({report.corrections_used} corrections)' if report.corrections_used else ''}"
              f"{'  (no motion planned: skipped)' if report.skipped else ''}"
              f"{f'  (the object turned {turn:.2f} rad in the world)' if turned(turn) else ''}")
    if result.finish:
        finish = result.finish
        finish_turn = finish.get("object_turn_rad", 0.0)
        print(f"finish on {finish['pusher']} (the last pusher's cone could not close the error): "
              f"d = {finish['distance_before']:.2e} -> {finish['distance_after']:.2e} "
              f"({finish['corrections_used']} corrections)"
              f"{f'  (the object turned {finish_turn:.2f} rad in the world)' if turned(finish_turn) else ''}")
        if turned(finish_turn):
            turns[finish["pusher"]] = max(turns.get(finish["pusher"], 0.0), finish_turn)
    if turns:
        print(f"note: on {', '.join(sorted(turns))} the object turned about its contact (up to "
              f"{max(turns.values()):.2f} rad in the world) instead of holding still while the pad slid in "
              f"the grasp: a pusher that touches the object at a single point holds no angle, and such pushes "
              f"are fragile to execute (README, Known limits)")
    _report_replans(result)
    timing = (f"sim time {result.sim_time_s:.1f} s, wall {result.wall_time_s:.1f} s, "
              f"real-time factor {result.realtime_factor:.2f}"
              + (f", planning {result.planning_time_s:.1f} s (the simulated clock waits)" if result.replans else ""))
    print(timing)
    if failure is not None:
        print(f"prepush simulate: simulation diverged: {failure}", file=sys.stderr)
        return 1
    print(f"final in-grasp state {_fmt(result.final_state)}, goal {_fmt(result.goal)} "
          f"(end of the plan, on its last face)")
    print(f"goal distance d = {result.goal_distance:.3e}")
    print(f"after the retract {_fmt(result.released_state)}: d = {result.released_goal_distance:.3e}")
    for eps in SUCCESS_THRESHOLDS:
        print(f"success at eps = {eps:.0e}: {'yes' if result.goal_distance <= eps else 'no'}")
    reached = result.goal_distance <= SUCCESS_THRESHOLDS[-1]
    print(f"prepush simulate: done: {timing}; goal distance {result.goal_distance:.2e}, "
          f"{'success' if reached else 'missed'} at eps = {SUCCESS_THRESHOLDS[-1]:.0e}", file=sys.stderr)
    return 0 if reached else 1


def _report_replans(result) -> None:
    """One line per re-plan (replan mode): when, why, from where, the sequences, the planning time."""
    for number, record in enumerate(result.replans, 1):
        after = " ".join(record.after) if record.after else "kept"
        print(f"re-plan {number} at sim {record.sim_time_s:.2f} s ({record.trigger}) from {_fmt(record.measured)}: "
              f"{' '.join(record.before) or '-'} -> {after}, {record.planning_time_s:.2f} s planning: "
              f"{record.outcome}")
