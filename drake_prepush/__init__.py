"""drake_prepush: probabilistic prehensile pushing on Drake.

Layers, each importing only from the ones before it:
scenario / geometry (problem data) -> mechanics (motion cones) -> formulation
(MathematicalProgram builders) -> solvers (NLP, branch-and-bound, RRT-MC) ->
plan (rollout, rounding, checks, JSON) -> systems (Drake diagram) -> views and CLI.
"""

__version__ = "0.1.0"
