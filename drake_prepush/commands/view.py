"""Show a plan in Meshcat: the object and its pad region, the pad's path, footprint and orientation.

The scene is the plan itself in the object frame (no robot, no simulation): the object outline
and pad region, each segment's pad-centre path in its pusher's colour, the pad's footprint and
orientation at every state, the real contact of each pusher (bright while its segments run),
and the pad moving along the path, in time with Meshcat's animation controls (Open Controls >
Animations: play, pause, scrub). --cones adds each segment's motion cone at its start state.

Without --record it serves the scene, prints its URL once and keeps serving until Ctrl-C. With
--record it writes a standalone HTML file (it plays in a browser with no server) and exits.
The file is loaded and checked as `prepush check` does; a plan that fails a check is still
shown, with each failure on stderr.

Examples:
  prepush view plan.json                      # open the printed URL; Ctrl-C to stop
  prepush view plan.json --record plan.html --cones

Exit codes: 0 shown or written (also for a plan that misses its goal or fails a check);
2 the file cannot be read or is not a plan, or the port cannot be served.
"""

from __future__ import annotations

import sys

from drake_prepush.errors import InputError


def add_arguments(parser) -> None:
    parser.add_argument("plan", metavar="PLAN.json", help="a plan file written by prepush plan")
    parser.add_argument("--record", metavar="OUT.html", help="write a standalone HTML of the scene and exit")
    parser.add_argument("--port", type=int, metavar="P",
                        help="serve on this port (default: the first free one from 7000)")
    parser.add_argument("--cones", action="store_true", help="also draw each segment's motion cone")


def start_meshcat(port: int | None, quiet: bool):
    """A Meshcat server; quiet: without Drake's "listening for connections" line."""
    import logging

    from pydrake.geometry import Meshcat, MeshcatParams

    if port is not None and not 1 <= port <= 65535:
        raise InputError(f"--port {port}: expected a port number in 1..65535")
    params = MeshcatParams()
    if port is not None:
        params.port = port
    logger = logging.getLogger("drake")
    level = logger.level
    if quiet:
        logger.setLevel(logging.WARNING)
    try:
        return Meshcat(params)
    except RuntimeError as error:
        raise InputError(f"--port {port}: cannot serve Meshcat there ({str(error).splitlines()[0]})") from None
    finally:
        logger.setLevel(level)


def serve_until_interrupted(meshcat, what: str, stream=None) -> None:
    """Prints the URL once (on `stream`, default stdout) and sleeps until Ctrl-C (or SIGTERM)."""
    import signal
    import time

    def stop(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, stop)
    try:
        print(f"meshcat: serving {what} at {meshcat.web_url()} (Ctrl-C to stop)", file=stream or sys.stdout, flush=True)
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        print("meshcat: stopped", file=sys.stderr)


def run(args) -> int:
    from drake_prepush.commands.outcome import goal_line, pushers_line
    from drake_prepush.plan import check_plan, load_plan
    from drake_prepush.scenario import scenario_from_dict
    from drake_prepush.systems.plan_scene import show_plan
    from drake_prepush import files

    if args.record is not None:           # before any work, so a bad path loses nothing
        files.check_distinct({"the plan": args.plan, "--record": args.record})
        files.check_writable(args.record, "--record", (".html",))
    plan = load_plan(args.plan)
    report = check_plan(plan)
    for failure in report.failures:
        print(f"prepush view: warning: {args.plan}: {failure}", file=sys.stderr)
    scenario = scenario_from_dict(plan["scenario"], source=f"{args.plan} (scenario)")
    meshcat = start_meshcat(args.port, quiet=True)   # the URL is printed once, below
    show_plan(meshcat, plan, scenario, cones=args.cones)
    verdict = goal_line(plan, distance=report.goal_distance, failures=len(report.failures), epsilon=report.epsilon)
    print(f"{args.plan}: {scenario.name}, {pushers_line(plan)}; {verdict}")   # the check's verdict, not the file's
    if args.record:
        files.write_atomic(args.record, meshcat.StaticHtml(), "--record")
        print(f"wrote {args.record} (open it in a browser; Open Controls > Animations plays it)")
        return 0
    serve_until_interrupted(meshcat, "the plan")
    return 0
