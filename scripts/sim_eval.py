"""Simulation evaluation (issue 6): `prepush experiment simulation` one simulation at a time, into
./sim_eval/ (simulation.csv, .md, .png, .json). Every other option is the experiment's, e.g.

  python scripts/sim_eval.py --methods nlp --pads spheres,hydroelastic --pairs 2 --objects sim_square
"""

import sys

from drake_prepush.cli import main

if __name__ == "__main__":
    sys.exit(main(["experiment", "simulation", "--workers", "1", "--out", "sim_eval", *sys.argv[1:]]))
