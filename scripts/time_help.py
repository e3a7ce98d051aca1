"""Wall time of `prepush --help` and `prepush plan --help`: the median of 5 runs each, in fresh processes.

The command line imports only the named subcommand's module, and a module's top level only
argparse-level things, so both should answer in well under 0.3 s on an idle machine.

  python scripts/time_help.py            # uses the `prepush` next to this Python, else python -m
"""

from __future__ import annotations

import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

RUNS = 5


def prepush_command() -> list[str]:
    beside = Path(sys.executable).with_name("prepush")
    if beside.exists():
        return [str(beside)]
    found = shutil.which("prepush")
    return [found] if found else [sys.executable, "-m", "drake_prepush.cli"]


def median_wall_s(command: list[str]) -> float:
    times = []
    for _ in range(RUNS):
        begin = time.perf_counter()
        subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
        times.append(time.perf_counter() - begin)
    return statistics.median(times)


def main() -> int:
    base = prepush_command()
    for extra in (["--help"], ["plan", "--help"]):
        command = base + extra
        print(f"{' '.join(['prepush', *extra]):<20} median of {RUNS}: {median_wall_s(command):.3f} s wall")
    return 0


if __name__ == "__main__":
    sys.exit(main())
