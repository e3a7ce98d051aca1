"""Benchmark issue 4: relaxation vs exact MINLP on every bundled numerical-study object.

For each object it runs `drake_prepush.experiments.compare.compare` (the same rows as
`prepush compare`) on K seeded instances at N = 3 with the scenario's four
pushers, and prints one summary line per object: the fraction of instances
where the relaxation's rounded plan is within 1% of the exact cost, the misses
that switch pushers more often, the median branch-and-bound time (wall and
CPU), the median time ratio, and, where SCIP ran, how many instances it
certified and the gaps. SCIP runs on the objects named by --scip (default: the
square), with --scip-time seconds per instance.

Wall times depend on the machine's load (they are shared here); CPU times
(process time) are printed beside them.

Usage:
  python scripts/bench_exact.py                          # 20 instances per object, SCIP on the square (10)
  python scripts/bench_exact.py --instances 5 --scip ""  # quick, no SCIP
  python scripts/bench_exact.py --objects square --scip square --scip-instances 10 --json out.json
"""

from __future__ import annotations

import argparse
import json
import sys

from drake_prepush.commands.compare import summary_lines
from drake_prepush.experiments.common import OBJECTS
from drake_prepush.experiments.compare import compare, summarise
from drake_prepush.minlp import scip
from drake_prepush.scenario import load_scenario


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--objects", default=",".join(OBJECTS), help="comma-separated scenario names")
    parser.add_argument("--instances", type=int, default=20, help="instances per object without SCIP (default 20)")
    parser.add_argument("--seed", type=int, default=1, help="instance seed (default 1)")
    parser.add_argument("--scip", default="square", help="objects also solved by SCIP (comma-separated; '' for none)")
    parser.add_argument("--scip-instances", type=int, default=10, help="instances of the SCIP runs (default 10)")
    parser.add_argument("--scip-seed", type=int, default=2, help="instance seed of the SCIP runs (default 2)")
    parser.add_argument("--scip-time", type=float, default=60.0, help="SCIP time limit per instance, s (default 60)")
    parser.add_argument("--json", help="write every row and summary here")
    args = parser.parse_args(argv)

    results = {}
    scip_objects = [name for name in args.scip.split(",") if name] if scip.available() else []
    for name in [n for n in args.objects.split(",") if n]:
        scenario = load_scenario(name)
        rows = compare(scenario, args.instances, args.seed, scip_solver=False)
        summary = summarise(rows)
        results[name] = {"rows": rows, "summary": summary}
        print(f"== {name}: {args.instances} instances, seed {args.seed}, N = {scenario.problem.num_steps}, "
              f"{len(scenario.pushers)} pushers")
        for line in summary_lines(summary):
            print(f"   {line}")
        if name in scip_objects:
            rows = compare(scenario, args.scip_instances, args.scip_seed, scip_solver=True,
                                 scip_time_s=args.scip_time)
            summary = summarise(rows)
            results[f"{name}+scip"] = {"rows": rows, "summary": summary}
            print(f"== {name} with SCIP: {args.scip_instances} instances, seed {args.scip_seed}, "
                  f"{args.scip_time:g} s each")
            for line in summary_lines(summary):
                print(f"   {line}")
        sys.stdout.flush()
    if args.json:
        with open(args.json, "w") as stream:
            json.dump(results, stream, indent=1, default=str)
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
