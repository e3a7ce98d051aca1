"""Where the NLP planner's time goes: solves per plan, SNOPT function evaluations and their cost.

The protocol, and what each printed column means, is drake_prepush.experiments.nlp_speed.profile (its module docstring).

Examples:
  python scripts/profile_nlp.py                          # 10 starts, N = 3
  python scripts/profile_nlp.py --steps 30 --starts 2 --objects square
"""

from __future__ import annotations

import argparse

from drake_prepush.experiments.common import OBJECTS
from drake_prepush.experiments.nlp_speed import call_overhead, profile


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--starts", type=int, default=10, help="start states per object (default 10)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--steps", type=int, nargs="*", default=[3], help="N values (default: 3)")
    parser.add_argument("--objects", nargs="*", default=list(OBJECTS))
    args = parser.parse_args()
    overhead = call_overhead()
    print(f"Python overhead per Eval of a trivial constraint (subtracted): {overhead * 1e6:.1f} us")
    for steps in args.steps:
        for name in args.objects:
            profile(name, steps, args.starts, args.seed, overhead)


if __name__ == "__main__":
    main()
