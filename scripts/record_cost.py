"""What `prepush simulate --record` costs: the same plan simulated with and without it, side by side.

Runs `prepush simulate PLAN` and `prepush simulate PLAN --record OUT.html` in turn (ABAB...,
--pairs times, fresh processes) and prints each run's wall and CPU time (user + system of the
child process, all its threads), the medians and their ratios. Exits 1 when recording costs more
than --limit (default 20 %) in CPU time, which the other jobs of a shared machine distort far less
than wall time. A sim_square plan takes about a minute per run, so one pair takes about two.

  prepush plan --scenario sim_square --force-margin 0.1 --out /tmp/p.json
  python scripts/record_cost.py /tmp/p.json --pairs 1
"""

from __future__ import annotations

import argparse
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def timed_run(command: list[str]) -> tuple[float, float]:
    """(wall s, CPU s) of one run of `command` in a fresh process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    begin = time.perf_counter()
    done = subprocess.run(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    elapsed = time.perf_counter() - begin
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode not in (0, 1):
        sys.exit(f"{' '.join(command)} failed ({done.returncode}): {done.stderr.strip().splitlines()[-1:]}")
    return elapsed, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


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
                wall, cpu = timed_run(prepush + log + extra)
                times[kind].append((wall, cpu))
                print(f"pair {pair + 1}, {kind}: {wall:.1f} s wall, {cpu:.1f} s CPU", flush=True)
    (plain_wall, plain_cpu), (recorded_wall, recorded_cpu) = (
        (statistics.median(w for w, _ in times[kind]), statistics.median(c for _, c in times[kind])) for kind in times)
    print(f"median wall: without --record {plain_wall:.1f} s, with --record {recorded_wall:.1f} s; "
          f"ratio {recorded_wall / plain_wall:.3f}")
    ratio = recorded_cpu / plain_cpu
    print(f"median CPU: without --record {plain_cpu:.1f} s, with --record {recorded_cpu:.1f} s; "
          f"ratio {ratio:.3f} (limit {1 + args.limit:.2f})")
    return 0 if ratio <= 1 + args.limit else 1


if __name__ == "__main__":
    sys.exit(main())
