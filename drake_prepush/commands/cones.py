"""Print the motion cone of every pusher at one pad position.

Each cone is given by its four edge twists, as state rates: (v_x, v_z) in m/s is
the pad centre's velocity relative to the object, in the object frame, and
omega in rad/s is the relative angular rate, counter-clockwise. A cone is
infeasible where the grasp cannot hold the object against gravity.

Example:
  prepush cones --scenario square --pad 0,0 --json

Exit codes: 0 done; 2 bad input (e.g. a pad centre off the object).
"""

from __future__ import annotations

from drake_prepush.errors import InputError


def parse_numbers(text: str, count: int, option: str, meaning: str):
    """Parses 'a,b,...' into `count` finite floats (a numpy array), or raises InputError naming the option."""
    import numpy as np

    from drake_prepush import files

    parts = [p.strip() for p in str(text).split(",")]
    try:
        values = np.array([float(p) for p in parts])
    except ValueError:
        values = None
    if values is None or len(values) != count or not np.all(np.isfinite(values)):
        raise InputError(f"{option} {files.quote(text)}: expected {count} comma-separated finite numbers ({meaning})")
    return values


def add_arguments(parser) -> None:
    parser.add_argument("--scenario", default="square", help="bundled scenario name or YAML path (default: square)")
    parser.add_argument("--pad", default="0,0", help="pad centre X,Z in the object frame, m (default: 0,0)")
    parser.add_argument("--pusher", help="only this pusher (by name)")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    parser.add_argument("--plot", metavar="FILE.png", help="draw the cones in 3-D with the object outline")


def cone_report(scenario, pad_xz, pusher_name: str | None = None) -> dict:
    from drake_prepush import mechanics

    indices = range(len(scenario.pushers)) if pusher_name is None else [scenario.pusher_index(pusher_name)]
    report = []
    for index in indices:
        cone = mechanics.motion_cone(scenario, index, pad_xz)
        report.append({
            "name": cone.pusher.name,
            "normal": cone.pusher.normal.tolist(),
            "contacts": cone.pusher.contacts.tolist(),
            "feasible": bool(cone.feasible),
            "edge_twists": cone.edges.tolist() if cone.feasible else [],
            "solid_angle_sr": cone.solid_angle_sr(),
        })
    return {"scenario": scenario.name, "pad": [float(v) for v in pad_xz],
            "grasp_holds": bool(mechanics.grasp_margin(scenario, pad_xz) > 0),
            "pushers": report}


def run(args) -> int:
    from drake_prepush import files

    if args.plot is not None:
        files.check_writable(args.plot, "--plot", files.PLOT_SUFFIXES)
    import json

    from drake_prepush.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    pad = parse_numbers(args.pad, 2, "--pad", "x, z in m")
    if not scenario.pad_region.contains(pad[None, :])[0]:
        raise InputError(
            f"--pad {files.quote(args.pad)}: the pad centre must lie on the object inset by the pad radius "
            f"{scenario.grasp.pad_radius_m} m; {scenario.pad_region.miss(pad)}")
    report = cone_report(scenario, pad, args.pusher)
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print(f"scenario {scenario.name}, pad at x = {pad[0]:.4f} m, z = {pad[1]:.4f} m; "
              f"grasp holds against gravity: {'yes' if report['grasp_holds'] else 'NO'}")
        for entry in report["pushers"]:
            print(f"\n{entry['name']} (normal {entry['normal']}, contacts {entry['contacts']})")
            if not entry["feasible"]:
                print("  no stable push: the grasp cannot hold the object here")
                continue
            print("  edge   v_x [m/s]   v_z [m/s]   omega [rad/s]")
            for k, (vx, vz, w) in enumerate(entry["edge_twists"], start=1):
                print(f"  {k:>4} {vx:>11.5f} {vz:>11.5f} {w:>15.3f}")
    if args.plot:
        from drake_prepush.views import plot_cones
        with files.atomic_output(args.plot, "--plot") as temporary:
            plot_cones(scenario, pad, report, temporary)
        if not args.json:
            print(f"\nwrote {args.plot}")
    return 0
