"""What `prepush simulate --record` costs: the same plan simulated with and without it, side by side.

Runs `prepush simulate PLAN` and `prepush simulate PLAN --record OUT.html` in turn (ABAB...,
--pairs times, fresh processes) and prints each run's wall time, the medians and their ratio.
Exits 1 when recording costs more than --limit (default 20 %). A sim_square plan takes about a
minute per run on a quiet 2-core machine, so the default (one pair) takes about two.

  prepush plan --scenario sim_square --force-margin 0.1 --out /tmp/p.json
  python scripts/record_cost.py /tmp/p.json --pairs 1
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def timed_run(command: list[str]) -> float:
    begin = time.perf_counter()
    done = subprocess.run(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    elapsed = time.perf_counter() - begin
    if done.returncode not in (0, 1):
        sys.exit(f"{' '.join(command)} failed ({done.returncode}): {done.stderr.strip().splitlines()[-1:]}")
    return elapsed


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("plan", help="a plan file to simulate")
    parser.add_argument("--pairs", type=int, default=1, help="runs of each kind, interleaved (default 1)")
    parser.add_argument("--limit", type=float, default=0.2, help="largest acceptable extra cost (default 0.2)")
    args = parser.parse_args()
    prepush = [sys.executable, "-m", "drake_prepush.cli", "simulate", args.plan]
    times = {"without --record": [], "with --record": []}
    with tempfile.TemporaryDirectory() as folder:
        log = ["--log", str(Path(folder) / "log.json")]
        for pair in range(args.pairs):
            for kind, extra in (("without --record", []), ("with --record", ["--record", str(Path(folder) / "r.html")])):
                seconds = timed_run(prepush + log + extra)
                times[kind].append(seconds)
                print(f"pair {pair + 1}, {kind}: {seconds:.1f} s wall", flush=True)
    plain, recorded = (statistics.median(times[kind]) for kind in times)
    ratio = recorded / plain
    print(f"median wall: without --record {plain:.1f} s, with --record {recorded:.1f} s; "
          f"ratio {ratio:.3f} (limit {1 + args.limit:.2f})")
    return 0 if ratio <= 1 + args.limit else 1


if __name__ == "__main__":
    sys.exit(main())
