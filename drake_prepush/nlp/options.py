"""How to build the NLP: the model choices (`Options`) and its numeric bounds and tolerances (`Tolerances`).

`Options` says which program is built (variable set, N, fixed pushers, cone and region model, force
margin and the exactly equivalent reparametrisations); `Options.tolerances` holds the numbers that only
bound or smooth it (speed limit, force bounds, probability floor, smoothing lengths, margins).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from drake_prepush.files import quote

VARIABLE_SETS = ("xi-p", "xi-p-T", "xi-p-P", "xi-p-P-T")
CONE_MODELS = ("exact", "polyhedral")
REGION_MODELS = ("cover", "sigmoid", "binary")
COVER_EXCLUDED = -1.0  # m, relief of a cover piece that does not hold the start (see Program.set_problem)
HORIZON_BOUNDS_S = (0.08, 2.8)  # T range when optimised (docs/mechanics.md, [R])


@dataclass(frozen=True)
class Tolerances:
    """Numeric bounds, smoothing lengths and margins of the program. Units in the comments."""

    speed_limit_mps: float | None = None # m/s, bound on |x_dot|, |z_dot| and |r e theta_dot| (with the exact
                                         # cone on the norm of the scaled twist); None: the scenario's
                                         # problem.speed_limit_mps, the limit `prepush check` tests
    generator_max: float = 10.0          # polyhedral: bound on the weights of the unit-norm scaled edges
    pusher_force_max: float = 10.0       # exact: bound on each edge force lambda_k, in friction budgets
    probability_floor: float = 1e-3      # p >= floor keeps log p finite and its curvature (1/p) moderate
    goal_smoothing: float = 1e-5         # m (or rad), eps of s(r) = sqrt(r^2 + eps^2) - eps
    path_smoothing: float = 1e-4         # m
    containment_margin_m: float = 1e-5   # m, keeps the solver's tolerance inside the pad region
    grasp_margin_min: float = 1e-3       # lower bound on grasp_margin(P_n) (dimensionless)
    cover_smoothing_m: float = 1e-5      # m, s of the smooth min/max of the cover constraint (each level of
                                         # it is at most s/2 more conservative than the exact one)

    def __post_init__(self):
        if self.speed_limit_mps is not None and not self.speed_limit_mps > 0:
            raise ValueError(f"speed_limit_mps = {quote(self.speed_limit_mps)}: expected a speed > 0 (m/s) or None")
        if not self.cover_smoothing_m > 0:
            raise ValueError(f"cover_smoothing_m = {quote(self.cover_smoothing_m)}: expected a length > 0 (m)")


@dataclass(frozen=True)
class Options:
    """Which program to build (model choices); its numbers are in `tolerances`."""

    variables: str = "xi-p-P-T"          # one of VARIABLE_SETS (Table I)
    num_steps: int | None = None         # N; None: the scenario's
    horizon_s: float | None = None       # s, T when fixed (and its initial value); None: the scenario's
    integer: bool = False                # binary p (exact MINLP), no entropy, switch count for KL
    pushers: tuple | None = None         # fixed pusher index per segment (p = 1), or None for all pushers
    cone: str = "exact"                  # "exact" (force balance, default) or "polyhedral" (paper's generators)
    twist_variables: bool = False        # exact cone + transcription: xi as variables with equalities
                                         # (True) or as expressions of lam, speed, P_n (False, fewer variables)
    region: str = "cover"                # containment of a non-convex object: "cover" (whole segments in one
                                         # piece of the smooth convex cover), "sigmoid" (also the states by
                                         # Eq. 11-12, the conservative sigmoid blend) or "binary" (Eq. 8, psi
                                         # binaries, big-M)
    region_piece: int | None = None      # non-convex object: every state in this one piece of the cover, by its
                                         # linear half-planes, instead of `region` (a route leg's single-pusher
                                         # tries: the piece is convex, so its states' segments stay in it)
    force_margin: float = 0.0            # exact cone: each edge force lam_k >= force_margin * sum_j lam_j
                                         # (fraction in [0, 0.25); 0: the paper's cone, its edges included)
    edge_pairs: bool = True              # exact cone, continuous p, xi as expressions: each pusher's force as
                                         # 3 pair forces instead of 4 edge forces (the 4th changes no wrench;
                                         # measured no faster in the polish, which keeps lam)
    variable_scaling: bool = True        # solver scaling (MathematicalProgram.SetVariableScaling): the states
                                         # in units of half the pad region's extent (x, z, and theta in rad by
                                         # the same number, as measured best), speeds and carried speeds in
                                         # units of tolerances.speed_limit_mps; the program's values are unchanged
    carried_steps: bool = True           # exact cone, transcription, continuous p, xi as expressions: the
                                         # carried speed w = p * speed is the variable (0 <= w <= vmax p),
                                         # speed = w / p (exactly equivalent; lowers the dynamics' degree)
    tolerances: Tolerances = field(default_factory=Tolerances)

    def __post_init__(self):
        if self.variables not in VARIABLE_SETS:
            raise ValueError(f"variables = {quote(self.variables)}: expected one of {', '.join(VARIABLE_SETS)}")
        if self.num_steps is not None and (isinstance(self.num_steps, bool) or int(self.num_steps) != self.num_steps
                                           or self.num_steps < 1):
            raise ValueError(f"num_steps = {quote(self.num_steps)}: expected an integer >= 1")
        if self.cone not in CONE_MODELS:
            raise ValueError(f"cone = {quote(self.cone)}: expected one of {', '.join(CONE_MODELS)}")
        if self.region not in REGION_MODELS:
            raise ValueError(f"region = {quote(self.region)}: expected one of {', '.join(REGION_MODELS)}")
        piece = self.region_piece
        if piece is not None and (isinstance(piece, bool) or not isinstance(piece, (int, np.integer)) or piece < 0):
            raise ValueError(f"region_piece = {quote(piece)}: expected None or a cover piece index >= 0")
        if not isinstance(self.tolerances, Tolerances):
            raise ValueError(f"tolerances = {quote(self.tolerances)}: expected a Tolerances")
        if self.cone == "polyhedral" and not self.twist_variables:
            raise ValueError("cone = 'polyhedral' needs twist_variables=True")
        margin = self.force_margin
        if (isinstance(margin, bool) or not isinstance(margin, (int, float, np.floating, np.integer))
                or not 0.0 <= margin < 0.25):
            # 0.25 would force all four edge forces equal: a single ray, no cone left.
            raise ValueError(f"force_margin = {quote(margin)}: expected a fraction of the total edge force "
                             f"in [0, 0.25)")
        if margin > 0 and self.cone != "exact":
            raise ValueError(f"force_margin = {quote(margin)}: applies to cone = 'exact' only (the polyhedral "
                             f"cone's weights are not forces); got cone = {quote(self.cone)}")

    @property
    def transcription(self) -> bool:
        return "P" in self.variables.split("-")

    @property
    def free_time(self) -> bool:
        return self.variables.endswith("-T")
