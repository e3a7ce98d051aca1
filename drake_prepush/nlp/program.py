"""The entropy-relaxed trajectory optimisation of [P] Eq. 9-14 as a Drake MathematicalProgram.

Variables (per push segment n = 0..N-1 and pusher m = 0..M-1):

* ``xi[n, m]``: the twist, in *scaled* state-rate coordinates
  ``(x_dot, z_dot, r e theta_dot)`` (m/s each; `mechanics.scaling`). Omega in raw
  units is 100-1000 times larger than v, so the solver sees the scaled twist.
  With the exact cone and direct transcription xi is an expression,
  speed * (u_f, u_tau / (r e)) of the limit-surface point u (fewer variables and
  constraints); in single shooting, or with ``twist_variables=True``, it is a
  variable tied to that expression by equalities (as expressions, rollout states
  would nest without bound). The scaled speed |xi| is at most
  ``speed_limit_mps`` (0.06 m/s, so a segment of T/N = 2/3 s moves the pad at
  most 4 cm, about half the object, and one of 2 s 12 cm, its diagonal). The
  motion cone is scale invariant, so this bound and T only fix how fast a push
  is, never which pushes exist. A tight bound matters for the relaxation: a
  pusher with a small p can otherwise carry the blended step of Eq. 9 with a
  large twist, and the argmax rounding (Eq. 10) then drops the motion.
* ``lam[n, m]``: the pusher's 4 friction-cone edge forces (>= 0, in units of the
  friction budget mu_s F_N, so O(1) for the solver) and
  ``speed[n, m]`` (m/s, >= 0), the exact motion-cone model (below). With
  ``force_margin`` f > 0 every edge force carries at least a fraction f of
  their sum, lam_k >= f sum_j lam_j (linear): both contact forces stay strictly
  inside their friction cones and the centre of pressure away from the ends of
  the line contact, so the twist is strictly inside the exact motion cone, a
  robustness margin for execution (0, the default, is [P]'s formulation).
  In the relaxed program (continuous p, xi as expressions; ``edge_pairs``, on
  by default) the variables are instead each pusher's 3 *pair forces*
  ``c[n, m]`` = (lam_1 + lam_2, lam_3 + lam_4, lam_1 - lam_2 + lam_3 - lam_4),
  in friction budgets: contact 1's and contact 2's total and the net tangential
  part. The two ends of a line contact lie on a line along its tangent, so
  their tangential edges have the same wrench and the pusher wrench depends on
  c alone (`mechanics.edge_pair_generators`); the fourth direction of lam is
  flat. The cone lam >= 0 becomes c_1, c_2 >= 0, |c_3| <= c_1 + c_2, and the
  force margin f becomes c_1, c_2 >= 2 f S, |c_3| <= (1 - 4 f) S with
  S = c_1 + c_2 (linear), exactly the pair forces of the lam that meet it;
  c_1, c_2 <= ``pusher_force_max`` (a bound on each contact's total, never
  active at the O(1) forces of a push). The solution's "lam" is the canonical
  split `mechanics.edge_pair_split` (in the cone, with the margin).
  There too (``carried_steps``, on by default) the variable is the *carried
  speed* ``w[n, m]`` = p speed (m/s, 0 <= w <= vmax p, linear), so the
  dynamics hold w u rather than p speed u; speed = w / p (p >= floor > 0) is
  an expression and the solution's "speed". Exactly equivalent, and the
  dynamics' degree drops by one.
* ``p[n, m]``: the pusher probabilities of Eq. 9, p >= ``probability_floor``,
  sum_m p = 1 (binary with ``integer=True``, for the exact MINLP).
* ``P[n]``, n = 0..N: the states (x m, z m, theta rad), the pad in the object
  frame. With "P" in the variable set they are decision variables tied by the
  dynamics as equality constraints (direct transcription); without, P_1..P_N
  are rollout expressions of the twists (single shooting). P_0 is always a
  variable pinned to the start by a bounding box, and the goal is a pinned
  variable too, so one built program serves every start/goal (`set_problem`).
* ``T``: the total time (s): a variable in [0.08, 2.8] with "T" in the set
  (mechanics.md 3.4), else fixed to the scenario's horizon.

Time convention: **delta = T / N**, so N segments last exactly T (mechanics.md
3.2 explains why [P]'s T/(N-1) gives N T/(N-1)). Dynamics (Eq. 6d, relaxed
as in Eq. 9): P_{n+1} = P_n + delta * sum_m p_n^m xi_n^m (xi unscaled).

Constraints: the motion cone of every pusher at every segment, evaluated at
the state the segment starts from (Eq. 6b). By default (``cone="exact"``) it
is the exact force balance on the limit surface (mechanics.md 2.2, 2.6,
`mechanics.exact_cone_residuals`): the pusher force sum_k lam_k w_k (lam >= 0
on the friction-cone edges) and gravity are balanced by a support wrench u on
the limit surface, u^T A u = 1, and the scaled twist is speed * (u_f, u_tau / (r e)),
the limit-surface normal. This is the generator form of the exact cone: the
edge forces generate it, as the edge twists generate the polyhedral one.
``cone="polyhedral"`` is the paper's generator form over edge twists,
xi = sum_k lam_k E_k(P_n) (mechanics.md 2.5), kept for parity; under gravity
it is far too large (for the floor it spans all of R^3, see mechanics.py), so
its plans fail the exact check. Further: the grasp holds at every state,
grasp_margin(P_n) >= ``grasp_margin_min`` (mechanics.md 2.3); |theta| <= the
scenario's limit; the pad stays in the pad region (Eq. 7, 11-12), with a margin
``containment_margin_m``:

* convex object: its exact half-planes at every state (a convex region holds
  the straight segment between two of its points);
* non-convex object, ``region="cover"`` (default): every *segment* in one piece
  of the region's overlapping convex cover (`geometry.Region.cover`: runs of
  slabs, so the T's stem runs on into the bar), as one smooth constraint per
  segment, Region.cover_value(P_n, P_{n+1}) >= margin: a smooth max over pieces
  of a smooth min of both ends' half-plane slacks, never looser than the exact
  test, at most ``cover_smoothing_m`` / 2 per level of the tree tighter (2 s,
  2e-5 m, for the T and L; tested within 3e-5 m) and exact away from corners.
  States alone would let a straight push cut the corner at a junction; sampled
  interior points (an earlier version: 31 points x 4 sigmoid constraints per
  segment instead of one constraint) still missed the corner between samples. P_0 may lie on the
  boundary: segment 0 is limited to the pieces that hold the start
  (set_problem pins their reliefs);
* ``region="sigmoid"``: also the paper's sigmoid blend of Eq. 11-12 at every
  state, made conservative (Region.smooth_constraints). It is redundant given
  the cover and costs a band 6/alpha wide beside each junction where no state,
  hence no goal, can be (``bench_nlp.py --random-goals``: T and L 95 % reached,
  against 100 % with the cover alone);
* ``region="binary"``: Eq. 8, binary psi per segment with big-M (the MINLP).

Cost (Eq. 14 with the corrected signs of mechanics.md 3.4), every term a handle
in ``Program.terms``:

* goal: lambda_s * s(||xz_N - xz_g||) + lambda_theta * s(|theta_N - theta_g|),
  with the smoothing s(r) = sqrt(r^2 + eps^2) - eps, eps = ``goal_smoothing``
  (1e-5 by default; s(r) is within eps of r and its slope reaches 0.9 at r = 2 eps,
  so the optimum sits within about 1e-6 of the goal; a plan's reported distance
  is always the exact d of its rounded rollout, computed in plan.make_plan);
* path: lambda_p * sum_n s(||xz_{n+1} - xz_n||) (on (x, z), as [R]; eps =
  ``path_smoothing``);
* entropy: lambda_e * sum_n H(p_n), H(p) = -sum_m p log p. *Adding* H drives p
  to one-hot ([P]'s printed sign does the opposite);
* kl: lambda_kl * sum_{n=0}^{N-2} KL(p_{n+1} || p_n) (Eq. 13, N-1 pairs).

With ``integer=True`` p is binary, the entropy term is dropped and the KL term
becomes lambda_kl * (number of switches) = lambda_kl * sum_n (1 - p_{n+1} . p_n).

With ``pushers`` (a fixed pusher per segment, used by the polish and by a
branch-and-bound leaf) each segment keeps only that pusher with p = 1.

Solver scaling (``variable_scaling``, on by default; values unchanged): SNOPT
sees the states P_1..P_N in units of half the pad region's extent and the
speeds (or carried speeds) in units of the speed limit, O(1) like p, the
forces and T (MathematicalProgram.SetVariableScaling).

Derivatives are exact: linear, bilinear and smooth terms are symbolic
expressions that Drake differentiates and evaluates in C++; the motion-cone
exact cone is polynomial (symbolic); the polyhedral cone, which needs the
closed-form edge solve, is a vectorised evaluator that returns its own
analytic Jacobian (`edge_twists_and_jacobian`, tested against
mechanics.edge_twists and its AutoDiffXd gradient). No finite differences.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydrake import symbolic as sym
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.solvers import MathematicalProgram

from drake_prepush import mechanics
from drake_prepush.scenario import Scenario

VARIABLE_SETS = ("xi-p", "xi-p-T", "xi-p-P", "xi-p-P-T")
CONE_MODELS = ("exact", "polyhedral")
REGION_MODELS = ("cover", "sigmoid", "binary")
COVER_EXCLUDED = -1.0  # m, relief of a cover piece that does not hold the start (see Program.set_problem)
HORIZON_BOUNDS_S = (0.08, 2.8)  # T range when optimised (mechanics.md 3.4, [R])


@dataclass(frozen=True)
class Options:
    """How to build the program. Units in the comments."""

    variables: str = "xi-p-P-T"          # one of VARIABLE_SETS (Table I)
    num_steps: int | None = None         # N; None: the scenario's
    horizon_s: float | None = None       # s, T when fixed (and its initial value); None: the scenario's
    integer: bool = False                # binary p (exact MINLP), no entropy, switch count for KL
    pushers: tuple | None = None         # fixed pusher index per segment (p = 1), or None for all pushers
    cone: str = "exact"                  # "exact" (force balance, default) or "polyhedral" (paper's generators)
    vectorised: bool = False             # exact cone + transcription: one Python evaluator per segment
                                         # (measured slower than the symbolic constraints; kept, tested)
    twist_variables: bool = False        # exact cone + transcription: xi as variables with equalities
                                         # (True) or as expressions of lam, speed, P_n (False, fewer variables)
    speed_limit_mps: float = 0.06        # m/s, bound on |x_dot|, |z_dot| and |r e theta_dot|
    generator_max: float = 10.0          # polyhedral: bound on the weights of the unit-norm scaled edges
    pusher_force_max: float = 10.0       # exact: bound on each edge force lambda_k, in friction budgets
    probability_floor: float = 1e-3      # p >= floor keeps log p finite and its curvature (1/p) moderate
    goal_smoothing: float = 1e-5         # m (or rad), eps of s(r) = sqrt(r^2 + eps^2) - eps
    path_smoothing: float = 1e-4         # m
    containment_margin_m: float = 1e-5   # m, keeps the solver's tolerance inside the pad region
    grasp_margin_min: float = 1e-3       # lower bound on grasp_margin(P_n) (dimensionless)
    region: str = "cover"                # containment of a non-convex object: "cover" (whole segments in one
                                         # piece of the smooth convex cover), "sigmoid" (also the states by
                                         # Eq. 11-12, the conservative sigmoid blend) or "binary" (Eq. 8, psi
                                         # binaries, big-M)
    cover_smoothing_m: float = 1e-5      # m, s of the smooth min/max of the cover constraint (each level of
                                         # it is at most s/2 more conservative than the exact one)
    force_margin: float = 0.0            # exact cone: each edge force lam_k >= force_margin * sum_j lam_j
                                         # (fraction in [0, 0.25); 0: the paper's cone, its edges included)
    edge_pairs: bool = True              # exact cone, continuous p, xi as expressions: each pusher's force as
                                         # 3 pair forces instead of 4 edge forces (the 4th changes no wrench;
                                         # measured no faster in the polish, which keeps lam)
    variable_scaling: bool = True        # solver scaling (MathematicalProgram.SetVariableScaling): the states
                                         # in units of half the pad region's extent (x, z, and theta in rad by
                                         # the same number, as measured best), speeds and carried speeds in
                                         # units of speed_limit_mps; the program's values are unchanged
    carried_steps: bool = True           # exact cone, transcription, continuous p, xi as expressions: the
                                         # carried speed w = p * speed is the variable (0 <= w <= vmax p),
                                         # speed = w / p (exactly equivalent; lowers the dynamics' degree)

    def __post_init__(self):
        if self.variables not in VARIABLE_SETS:
            raise ValueError(f"variables = {self.variables!r}: expected one of {', '.join(VARIABLE_SETS)}")
        if self.num_steps is not None and (isinstance(self.num_steps, bool) or int(self.num_steps) != self.num_steps
                                           or self.num_steps < 1):
            raise ValueError(f"num_steps = {self.num_steps!r}: expected an integer >= 1")
        if self.cone not in CONE_MODELS:
            raise ValueError(f"cone = {self.cone!r}: expected one of {', '.join(CONE_MODELS)}")
        if self.region not in REGION_MODELS:
            raise ValueError(f"region = {self.region!r}: expected one of {', '.join(REGION_MODELS)}")
        if not self.cover_smoothing_m > 0:
            raise ValueError(f"cover_smoothing_m = {self.cover_smoothing_m!r}: expected a length > 0 (m)")
        if self.cone == "polyhedral" and not self.twist_variables:
            raise ValueError("cone = 'polyhedral' needs twist_variables=True")
        margin = self.force_margin
        if (isinstance(margin, bool) or not isinstance(margin, (int, float, np.floating, np.integer))
                or not 0.0 <= margin < 0.25):
            # 0.25 would force all four edge forces equal: a single ray, no cone left.
            raise ValueError(f"force_margin = {margin!r}: expected a fraction of the total edge force "
                             f"in [0, 0.25)")
        if margin > 0 and self.cone != "exact":
            raise ValueError(f"force_margin = {margin!r}: applies to cone = 'exact' only (the polyhedral "
                             f"cone's weights are not forces); got cone = {self.cone!r}")

    @property
    def transcription(self) -> bool:
        return "P" in self.variables.split("-")

    @property
    def free_time(self) -> bool:
        return self.variables.endswith("-T")


# ----------------------------------------------------------------------------------------------------
# Motion-cone edges with their Jacobian, vectorised over pushers.

def _about_pad_affine(wrenches: np.ndarray):
    """[w]_S = (f, tau - s x f) is affine in s = (x, z): returns (value at s=0, d/dx, d/dz).

    wrenches: (..., 3) about O. s x f = x f_z - z f_x, so d tau_S/dx = -f_z, d tau_S/dz = f_x.
    """
    w = np.asarray(wrenches, dtype=float)
    zero = np.zeros_like(w[..., 0])
    d_dx = np.stack([zero, zero, -w[..., 1]], axis=-1)
    d_dz = np.stack([zero, zero, w[..., 0]], axis=-1)
    return w, d_dx, d_dz


@dataclass(frozen=True)
class EdgeModel:
    """Precomputed data of the closed-form edge solve (mechanics.solve_edges) for a set of pushers."""

    a_diag: np.ndarray      # (3,) diagonal of A
    u0: np.ndarray          # (K, 4, 3) u = -[w_e]_S / budget at s = 0
    du: np.ndarray          # (K, 4, 3, 2) d u / d s
    q0: np.ndarray          # (3,) q = -[w_g]_S / budget at s = 0
    dq: np.ndarray          # (3, 2)
    out_scale: np.ndarray   # (3,) turns A u_hat into scaled twists: (1, 1, r e) * a_diag

    @classmethod
    def build(cls, scenario: Scenario, pusher_indices) -> "EdgeModel":
        budget = scenario.grasp.friction_budget_N
        wrenches = np.array([mechanics.edge_wrenches(scenario.pushers[int(i)]) for i in pusher_indices])
        w0, wx, wz = _about_pad_affine(wrenches)
        g0, gx, gz = _about_pad_affine(mechanics.gravity_wrench(scenario))
        a_diag = np.diag(scenario.grasp.limit_surface_matrix).copy()
        return cls(a_diag=a_diag, u0=-w0 / budget, du=-np.stack([wx, wz], axis=-1) / budget,
                   q0=-g0 / budget, dq=-np.stack([gx, gz], axis=-1) / budget,
                   out_scale=a_diag * mechanics.scaling(scenario))


def edge_twists_and_jacobian(model: EdgeModel, pad_xz) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Scaled edge twists (K, 4, 3), their Jacobian d/d(x, z) (K, 4, 3, 2) and the grasp margin.

    The same closed form as mechanics.solve_edges (a_+ root, mechanics.md 2.3-2.4),
    vectorised over pushers and edges with its analytic derivative, because
    the solver calls it hundreds of times per solve. Scaled twists have unit norm.
    """
    s = np.asarray(pad_xz, dtype=float)
    a_diag = model.a_diag
    u = model.u0 + model.du @ s                               # (K, 4, 3)
    du = model.du                                             # (K, 4, 3, 2)
    q = model.q0 + model.dq @ s                               # (3,)
    dq = model.dq                                             # (3, 2)
    alpha = np.einsum("c,kec,kec->ke", a_diag, u, u)
    d_alpha = 2 * np.einsum("c,kec,kecj->kej", a_diag, u, du)
    beta = np.einsum("c,kec,c->ke", a_diag, u, q)
    d_beta = np.einsum("c,kecj,c->kej", a_diag, du, q) + np.einsum("c,kec,cj->kej", a_diag, u, dq)
    gamma = float(np.sum(a_diag * q * q) - 1.0)
    d_gamma = 2 * np.einsum("c,c,cj->j", a_diag, q, dq)
    disc = beta * beta - alpha * gamma
    root = np.sqrt(np.maximum(disc, 0.0))
    d_disc = 2 * beta[..., None] * d_beta - d_alpha * gamma - alpha[..., None] * d_gamma
    d_root = d_disc / (2 * np.maximum(root, 1e-300))[..., None]
    a = (-beta + root) / alpha
    d_a = ((-d_beta + d_root) - a[..., None] * d_alpha) / alpha[..., None]
    u_hat = a[..., None] * u + q                                                  # (K, 4, 3)
    d_u_hat = d_a[:, :, None, :] * u[..., None] + a[..., None, None] * du + dq    # (K, 4, 3, 2)
    return u_hat * model.out_scale, d_u_hat * model.out_scale[:, None], -gamma


class _Evaluator:
    """A Python constraint evaluator with its own exact Jacobian: subclasses define
    values_and_jacobian(x) -> (values, d values / d x); called with AutoDiffXd inputs (as SNOPT
    does) it chains that Jacobian with the inputs' gradients, with floats it returns the values."""

    def __call__(self, x):
        if x.dtype == object:
            value, jac = self.values_and_jacobian(ExtractValue(x).reshape(-1))
            return InitializeAutoDiff(value, jac @ ExtractGradient(x))
        return self.values_and_jacobian(np.asarray(x, dtype=float))[0]


class _ConeResidual(_Evaluator):
    """Evaluator of r = xi - sum_k lam_k E_k(s) for one segment (all its pushers), with its Jacobian.

    Inputs, in order: the variables that define the segment's start position s
    (see `state_map`), xi (K, 3) scaled, lam (K, 4). Outputs: r (K * 3,).
    `state_map(values) -> (s (2,), ds/dstate_inputs (2, n_state))`.
    """

    def __init__(self, model: EdgeModel, count: int, state_inputs: int, state_map):
        self.model, self.count, self.state_inputs, self.state_map = model, count, state_inputs, state_map

    def values_and_jacobian(self, x: np.ndarray):
        k, ns = self.count, self.state_inputs
        xi = x[ns:ns + 3 * k].reshape(k, 3)
        lam = x[ns + 3 * k:].reshape(k, 4)
        s, ds = self.state_map(x[:ns])
        edges, d_edges, _ = edge_twists_and_jacobian(self.model, s)
        value = xi - np.einsum("ke,kec->kc", lam, edges)
        jac = np.zeros((3 * k, len(x)))
        d_s = -np.einsum("ke,kecj->kcj", lam, d_edges).reshape(3 * k, 2)
        jac[:, :ns] = d_s @ ds
        jac[:, ns:ns + 3 * k] = np.eye(3 * k)
        block = -np.transpose(edges, (0, 2, 1))                      # (K, 3, 4): d r_c / d lam_e
        for i in range(k):
            jac[3 * i:3 * i + 3, ns + 3 * k + 4 * i:ns + 3 * k + 4 * i + 4] = block[i]
        return value.reshape(-1), jac


# ----------------------------------------------------------------------------------------------------

class _SegmentResidual(_Evaluator):
    """Exact cone (Eq. 6b) and dynamics (Eq. 6d) of one transcribed segment, with analytic Jacobian.

    The same equations as the symbolic path (mechanics.support_wrench,
    limit_surface_value, xi = speed * (u_f, u_tau / (r e))), vectorised over the
    segment's K pushers because the solver evaluates them hundreds of times.
    Inputs: P_n (3), P_{n+1} (3), lam (K, 4) in friction budgets, speed (K,),
    then p (K,) when p are variables, then T when T is a variable. Outputs:
    u_k^T A u_k - 1 (K,) and P_{n+1} - P_n - (T/N) sum_k p_k xi_k / scale (3,).
    """

    def __init__(self, scenario: Scenario, pushers, num_steps: int, p_const=None, horizon=None):
        self.K = len(pushers)
        self.W = np.array([mechanics.edge_wrenches(scenario.pushers[int(i)]) for i in pushers])  # (K, 4, 3)
        self.w_g = mechanics.gravity_wrench(scenario)
        self.budget = scenario.grasp.friction_budget_N
        self.re = scenario.grasp.torsion_radius_m
        self.a_diag = np.diag(scenario.grasp.limit_surface_matrix)
        self.inv_scale = 1.0 / mechanics.scaling(scenario)
        self.N = num_steps
        self.p_const = None if p_const is None else np.asarray(p_const, dtype=float)
        self.horizon = horizon

    def values_and_jacobian(self, x: np.ndarray):
        K, W, budget, re = self.K, self.W, self.budget, self.re
        Pn, Pn1 = x[0:3], x[3:6]
        lam = x[6:6 + 4 * K].reshape(K, 4)
        speed = x[6 + 4 * K:6 + 5 * K]
        offset = 6 + 5 * K
        if self.p_const is None:
            p = x[offset:offset + K]
            offset += K
        else:
            p = self.p_const
        T = x[offset] if self.horizon is None else self.horizon
        sx, sz = Pn[0], Pn[1]
        total = self.w_g + budget * np.einsum("ke,kec->kc", lam, W)          # (K, 3) about O
        u = -np.stack([total[:, 0], total[:, 1], total[:, 2] - (sx * total[:, 1] - sz * total[:, 0])],
                      axis=1) / budget                                       # (K, 3) about the pad
        # d u / d lam (K, 3, 4) and d u / d (x, z) (K, 3, 2).
        Wp = np.stack([W[..., 0], W[..., 1], W[..., 2] - (sx * W[..., 1] - sz * W[..., 0])], axis=-1)
        du_dlam = -np.transpose(Wp, (0, 2, 1))
        du_ds = np.zeros((K, 3, 2))
        du_ds[:, 2, 0] = total[:, 1] / budget
        du_ds[:, 2, 1] = -total[:, 0] / budget
        ls = np.einsum("c,kc,kc->k", self.a_diag, u, u) - 1.0
        dls_du = 2 * self.a_diag * u                                          # (K, 3)
        normal = u * np.array([1.0, 1.0, 1.0 / re])                            # (K, 3) scaled twist / speed
        xi = speed[:, None] * normal
        step = T / self.N
        rate = np.einsum("k,kc->c", p, xi) * self.inv_scale
        dyn = Pn1 - Pn - step * rate
        values = np.concatenate([ls, dyn])

        count = len(x)
        jac = np.zeros((K + 3, count))
        lam_cols = slice(6, 6 + 4 * K)
        speed_cols = slice(6 + 4 * K, 6 + 5 * K)
        # Limit-surface rows.
        jac[np.arange(K)[:, None], 6 + 4 * np.arange(K)[:, None] + np.arange(4)] = np.einsum(
            "kc,kce->ke", dls_du, du_dlam)
        jac[:K, 0:2] = np.einsum("kc,kcj->kj", dls_du, du_ds)
        # Dynamics rows: d xi_k = speed_k * diag(1, 1, 1/re) d u_k + normal_k d speed_k.
        weight = (step * p)[:, None, None] * speed[:, None, None] * np.array([1.0, 1.0, 1.0 / re])[None, :, None]
        scale_rows = self.inv_scale[None, :, None]
        d_rate_dlam = weight * du_dlam * scale_rows                            # (K, 3, 4)
        jac[K:, lam_cols] = -np.transpose(d_rate_dlam, (1, 0, 2)).reshape(3, 4 * K)
        jac[K:, 0:2] = -np.eye(3)[:, :2] - np.einsum("kcj->cj", weight * du_ds * scale_rows)
        jac[K:, 2] = -np.eye(3)[:, 2]
        jac[K:, 3:6] = np.eye(3)
        jac[K:, speed_cols] = -(step * p)[None, :] * (normal * self.inv_scale).T
        col = 6 + 5 * K
        if self.p_const is None:
            jac[K:, col:col + K] = -step * (xi * self.inv_scale).T
            col += K
        if self.horizon is None:
            jac[K:, col] = -rate / self.N
        return values, jac


class _CoverResidual(_Evaluator):
    """Evaluator of the cover constraint of every segment at once (Region.cover_value), with its Jacobian.

    Inputs: (x, z) of P_1..P_N (2N), then the L reliefs. Outputs: g_n (N,),
    segment 0 through the ends (P_1, P_1) with the reliefs (P_0 is pinned, see
    _build), segment n >= 1 through (P_n, P_{n+1}). Numerically the symbolic
    cover_value of the same ends; one vectorised call instead of N symbolic trees.
    """

    def __init__(self, region, num_steps: int, smoothing: float):
        self.region, self.N, self.smoothing = region, num_steps, smoothing
        self.L = len(region.cover)

    def values_and_jacobian(self, x: np.ndarray):
        N, L = self.N, self.L
        xz = x[:2 * N].reshape(N, 2)
        relief = np.zeros((N, L))
        relief[0] = x[2 * N:]
        ends = np.stack([np.vstack([xz[:1], xz[:-1]]), xz], axis=1)      # (N, 2, 2): (P_1, P_1), (P_n, P_n+1)
        value, d_ends, d_relief = self.region.cover_value_and_gradient(ends, self.smoothing, relief)
        jac = np.zeros((N, 2 * N + L))
        jac[0, 0:2] = d_ends[0, 0] + d_ends[0, 1]
        rows = np.arange(1, N)[:, None]
        columns = 2 * rows + np.arange(2)[None, :]               # x, z of P_{n+1} (input n)
        jac[rows, columns - 2] = d_ends[1:, 0]
        jac[rows, columns] = d_ends[1:, 1]
        jac[0, 2 * N:] = d_relief[0]
        return value, jac


def smooth_abs(value, eps: float):
    """s(r) = sqrt(r^2 + eps^2) - eps: within eps of |r|, smooth at 0."""
    return sym.sqrt(value * value + eps * eps) - eps


def smooth_norm(dx, dz, eps: float):
    return sym.sqrt(dx * dx + dz * dz + eps * eps) - eps


def entropy(p) -> Any:
    """H(p) = -sum p log p (nats); generic over floats and Expressions (p > 0)."""
    log = np.log if np.asarray(p).dtype != object else sym.log
    return -sum(v * log(v) for v in p)


def kl_divergence(p, q) -> Any:
    """KL(p || q) = sum p (log p - log q) >= 0, 0 iff p == q (p, q > 0)."""
    log = np.log if np.asarray(p).dtype != object and np.asarray(q).dtype != object else sym.log
    return sum(a * (log(a) - log(b)) for a, b in zip(p, q))


@dataclass
class Program:
    """A built program and its variable arrays. Arrays hold Variables or Expressions (object dtype)."""

    prog: MathematicalProgram
    scenario: Scenario
    options: Options
    num_steps: int
    pusher_ids: np.ndarray          # (N, K) scenario pusher index of each (segment, slot)
    xi: np.ndarray                  # (N, K, 3) scaled twists
    lam: np.ndarray                 # (N, K, 4) edge forces, or None with pair forces (`pairs`)
    p: np.ndarray                   # (N, K) variables, or constant 1.0 with fixed pushers
    P: np.ndarray                   # (N+1, 3) Variables (transcription) or Expressions (rollout)
    T: Any                          # Variable or float, s
    start: np.ndarray               # (3,) Variables pinned to the start
    goal: np.ndarray                # (3,) Variables pinned to the goal
    terms: dict                     # name -> symbolic Expression of the cost term (weights included)
    scale: np.ndarray               # (3,) mechanics.scaling
    start_box: Any = None
    goal_box: Any = None
    speed: Any = None               # (N, K) scaled twist norms (exact cone), m/s
    psi: Any = None                 # (N, L) binary piece of each segment P_n..P_{n+1} (region="binary", Eq. 8)
    relief_box: Any = None          # pins the cover reliefs of segment 0 (non-convex, region cover/sigmoid)
    carried: Any = None             # (N, K) carried speeds w = p * speed (Options.carried_steps), m/s; then
                                    # `speed` holds the Expressions w / p
    pairs: Any = None               # (N, K, 3) pair forces (Options.edge_pairs), friction budgets; then
                                    # `lam` is None and the solution's "lam" is their canonical split

    def set_lam_guess(self, n: int, k: int, lam) -> None:
        """Initial guess of the 4 edge forces of segment n, slot k (friction budgets)."""
        lam = np.asarray(lam, dtype=float)
        if self.pairs is None:
            self.prog.SetInitialGuess(self.lam[n, k], lam)
        else:
            self.prog.SetInitialGuess(self.pairs[n, k], mechanics.PAIR_MAP @ lam)

    def lam_values(self, get) -> np.ndarray:
        """(N, K, 4) edge forces at a solution, `get(variables) -> values`."""
        if self.pairs is None:
            return get(self.lam.reshape(-1)).reshape(self.lam.shape)
        pairs = get(self.pairs.reshape(-1)).reshape(self.pairs.shape)
        return mechanics.edge_pair_split(pairs, self.options.force_margin)

    def set_speed_guess(self, speed, p=None) -> None:
        """Initial guess of the speeds (N, K) m/s; with carried speeds also needs p (N, K), w = p speed."""
        speed = np.asarray(speed, dtype=float).reshape(self.num_steps, -1)
        if self.carried is None:
            self.prog.SetInitialGuess(self.speed.reshape(-1), speed.reshape(-1))
        else:
            p = np.asarray(p, dtype=float).reshape(speed.shape)
            self.prog.SetInitialGuess(self.carried.reshape(-1), (p * speed).reshape(-1))

    @property
    def twist_variables(self) -> bool:
        """True when xi holds decision variables (else expressions of lam, speed and the states)."""
        return isinstance(self.xi.flat[0], sym.Variable)

    @property
    def delta(self):
        """The time step delta = T / N (s); an Expression when T is a variable."""
        return self.T / self.num_steps

    def set_problem(self, start, goal) -> None:
        """Pins P_0 and the goal variables (updates the bounding boxes; no rebuild)."""
        start = np.asarray(start, dtype=float).reshape(3)
        goal = np.asarray(goal, dtype=float).reshape(3)
        self.start_box.evaluator().set_bounds(start, start)
        self.goal_box.evaluator().set_bounds(goal, goal)
        if self.relief_box is not None:
            held = self.scenario.pad_region.cover_membership(start)
            relief = np.where(held, 0.0, COVER_EXCLUDED)
            self.relief_box.evaluator().set_bounds(relief, relief)

    def unscaled(self, scaled_twists) -> np.ndarray:
        return np.asarray(scaled_twists, dtype=float) / self.scale

    def value(self, result, expression) -> float:
        """Evaluates an expression (or a float) at a solution."""
        if isinstance(expression, (float, int, np.floating)):
            return float(expression)
        if isinstance(expression, sym.Variable):
            return float(result.GetSolution(expression))
        return float(result.GetSolution(_as_expression(expression)).Evaluate())

    def solution(self, result) -> dict:
        """Float arrays at a solution: xi (unscaled state rates), lam, p, P, T and each cost term."""
        get = result.GetSolution
        states = np.array([[self.value(result, e) for e in row] for row in self.P])
        p = np.array([[self.value(result, e) for e in row] for row in self.p])
        return {
            "xi": self.unscaled(np.array([self.value(result, e) for e in self.xi.reshape(-1)]).reshape(self.xi.shape)),
            "lam": self.lam_values(get),
            "speed": None if self.speed is None else (
                get(self.speed.reshape(-1)).reshape(self.speed.shape) if self.carried is None
                else get(self.carried.reshape(-1)).reshape(self.carried.shape) / p),
            "p": p,
            "P": states,
            "T": self.value(result, self.T),
            "terms": {name: self.value(result, expr) for name, expr in self.terms.items()},
        }


def _as_expression(value) -> sym.Expression:
    return value if isinstance(value, sym.Expression) else sym.Expression(value)


def build_program(scenario: Scenario, start=None, goal=None, options: Options | None = None) -> Program:
    """Builds the relaxation (or, with options, the polish / MINLP variants) for one problem size.

    start, goal: (3,) states; default the scenario's. They can be changed later
    with Program.set_problem without rebuilding.
    """
    options = options or Options()
    with np.errstate(invalid="ignore"):  # numpy flags object arrays of Variables spuriously
        return _build(scenario, start, goal, options)


def _build(scenario, start, goal, options) -> Program:
    N = int(options.num_steps or scenario.problem.num_steps)
    horizon = float(options.horizon_s or scenario.problem.horizon_s)
    M = len(scenario.pushers)
    if options.pushers is not None:
        fixed = [int(i) for i in options.pushers]
        if len(fixed) != N:
            raise ValueError(f"pushers = {fixed}: expected one pusher index per segment ({N})")
        if any(not 0 <= i < M for i in fixed):
            raise ValueError(f"pushers = {fixed}: expected indices in 0..{M - 1}")
        pusher_ids = np.array(fixed).reshape(N, 1)
    else:
        pusher_ids = np.tile(np.arange(M), (N, 1))
    K = pusher_ids.shape[1]
    weights = scenario.weights
    scale = mechanics.scaling(scenario)
    prog = MathematicalProgram()

    start_vars = prog.NewContinuousVariables(3, "P0")
    goal_vars = prog.NewContinuousVariables(3, "goal")
    start = scenario.problem.start if start is None else start
    goal = scenario.problem.goal if goal is None else goal
    start_box = prog.AddBoundingBoxConstraint(np.asarray(start, float), np.asarray(start, float), start_vars)
    goal_box = prog.AddBoundingBoxConstraint(np.asarray(goal, float), np.asarray(goal, float), goal_vars)

    if options.free_time:
        T = prog.NewContinuousVariables(1, "T")[0]
        prog.AddBoundingBoxConstraint(*HORIZON_BOUNDS_S, T)
        prog.SetInitialGuess(T, min(max(horizon, HORIZON_BOUNDS_S[0]), HORIZON_BOUNDS_S[1]))
    else:
        T = horizon
    delta = T / N

    vmax = options.speed_limit_mps
    # Single shooting keeps xi as variables: as expressions of lam, speed and P_n, every rollout
    # state would nest all earlier ones and the expressions would grow without bound.
    twist_variables = options.twist_variables or not options.transcription
    relaxed_p = options.pushers is None and not options.integer
    generators = None
    if (options.edge_pairs and options.cone == "exact" and relaxed_p and not twist_variables
            and not options.vectorised):
        generators = {int(m): mechanics.edge_pair_generators(scenario.pushers[int(m)])
                      for m in np.unique(pusher_ids)}
        if any(g is None for g in generators.values()):
            generators = None
    lam = pairs = None
    lam_max = options.generator_max if options.cone == "polyhedral" else options.pusher_force_max
    f = options.force_margin
    if generators is not None:
        # Pair forces c = (lam_1 + lam_2, lam_3 + lam_4, lam_1 - lam_2 + lam_3 - lam_4) (mechanics.
        # edge_pair_generators): c_1, c_2 in [2 f S, lam_max] and |c_3| <= (1 - 4 f) S, S = c_1 + c_2, is
        # exactly the set of pair forces of the 4 edge forces with lam_k >= f sum_j lam_j
        # (mechanics.edge_pair_split gives such a lam), with each contact's total c_i <= lam_max.
        pairs = prog.NewContinuousVariables(N * K * 3, "c").reshape(N, K, 3)
        prog.AddBoundingBoxConstraint(np.tile([0.0, 0.0, -2 * lam_max], N * K),
                                      np.tile([lam_max, lam_max, 2 * lam_max], N * K), pairs.reshape(-1))
        rows = [[1 - 4 * f, 1 - 4 * f, -1.0], [1 - 4 * f, 1 - 4 * f, 1.0]]
        if f > 0:
            rows += [[1 - 2 * f, -2 * f, 0.0], [-2 * f, 1 - 2 * f, 0.0]]
        rows = np.array(rows)
        for n in range(N):
            for k in range(K):
                prog.AddLinearConstraint(rows, np.zeros(len(rows)), np.full(len(rows), np.inf), pairs[n, k])
    else:
        lam = prog.NewContinuousVariables(N * K * 4, "lam").reshape(N, K, 4)
        prog.AddBoundingBoxConstraint(0.0, lam_max, lam.reshape(-1))
        if f > 0:
            # lam_k - f sum_j lam_j >= 0 for each of a pusher's 4 edges: strictly inside the cone.
            margin_rows = np.eye(4) - f * np.ones((4, 4))
            for n in range(N):
                for k in range(K):
                    prog.AddLinearConstraint(margin_rows, np.zeros(4), np.full(4, np.inf), lam[n, k])
    if twist_variables:
        xi = prog.NewContinuousVariables(N * K * 3, "xi").reshape(N, K, 3)
        prog.AddBoundingBoxConstraint(-vmax, vmax, xi.reshape(-1))
    else:
        xi = np.empty((N, K, 3), dtype=object)   # filled with expressions below
    if options.pushers is not None:
        p = np.ones((N, K))
    elif options.integer:
        p = prog.NewBinaryVariables(N * K, "p").reshape(N, K)
    else:
        p = prog.NewContinuousVariables(N * K, "p").reshape(N, K)
        prog.AddBoundingBoxConstraint(options.probability_floor, 1.0, p.reshape(-1))
    if options.pushers is None:
        for n in range(N):
            prog.AddLinearEqualityConstraint(np.ones((1, K)), [1.0], p[n])   # Eq. 6e / 9

    speed = carried = None
    # The carried speed w = p * speed replaces speed as the variable where the product p * speed
    # appears only in the dynamics (p continuous and >= floor > 0, xi an expression).
    use_carried = (options.carried_steps and options.cone == "exact" and options.transcription
                   and not twist_variables and not options.vectorised
                   and options.pushers is None and not options.integer)
    if use_carried:
        carried = prog.NewContinuousVariables(N * K, "w").reshape(N, K)
        prog.AddBoundingBoxConstraint(0.0, vmax, carried.reshape(-1))
        # w <= vmax p, i.e. speed = w / p <= vmax (linear).
        prog.AddLinearConstraint(np.hstack([np.eye(N * K), -vmax * np.eye(N * K)]), np.full(N * K, -np.inf),
                                 np.zeros(N * K), np.concatenate([carried.reshape(-1), p.reshape(-1)]))
        speed = np.array([[carried[n, k] / p[n, k] for k in range(K)] for n in range(N)], dtype=object)
    elif options.cone == "exact":
        speed = prog.NewContinuousVariables(N * K, "speed").reshape(N, K)
        prog.AddBoundingBoxConstraint(0.0, vmax, speed.reshape(-1))   # |xi_scaled| = speed <= vmax
    steps = np.empty((N, K, 3), dtype=object) if use_carried else None   # p xi, scaled (carried steps)
    if options.variable_scaling:
        speed_variables = carried if use_carried else (speed if options.cone == "exact" else None)
        for v in ([] if speed_variables is None else speed_variables.reshape(-1)):
            prog.SetVariableScaling(v, vmax)

    budget = scenario.grasp.friction_budget_N
    re = scenario.grasp.torsion_radius_m

    def exact_cone(n, pad):
        """Eq. 6b with the exact cone at P_n for every pusher of segment n (mechanics.md 2.6)."""
        for k in range(K):
            pusher = scenario.pushers[int(pusher_ids[n, k])]
            # lam is in units of the friction budget (dimensionless, O(1)) for conditioning.
            if twist_variables:
                residuals = mechanics.exact_cone_residuals(scenario, pusher, pad, budget * lam[n, k],
                                                           speed[n, k], xi[n, k] / scale)
                for residual in residuals:
                    prog.AddConstraint(_as_expression(residual), 0.0, 0.0)
            else:
                if pairs is not None:
                    u = mechanics.support_wrench_of(scenario, pad,
                                                    budget * (pairs[n, k] @ generators[int(pusher_ids[n, k])]))
                else:
                    u = mechanics.support_wrench(scenario, pusher, pad, budget * lam[n, k])
                prog.AddConstraint(_as_expression(mechanics.limit_surface_value(scenario, u)), 1.0, 1.0)
                # The scaled twist is the limit-surface normal times the speed (see exact_cone_residuals).
                xi[n, k] = np.array([speed[n, k] * u[0], speed[n, k] * u[1], speed[n, k] * u[2] / re])
                if steps is not None:   # p xi = w (u_f, u_tau / (r e)), no division in the program
                    steps[n, k] = np.array([carried[n, k] * u[0], carried[n, k] * u[1], carried[n, k] * u[2] / re])

    def rate(n):
        # Blended state rate of segment n (Eq. 9): sum_m p xi, unscaled.
        if steps is not None:
            return sum(steps[n, k] for k in range(K)) / scale
        return sum(p[n, k] * xi[n, k] for k in range(K)) / scale

    if options.transcription:
        P_vars = prog.NewContinuousVariables(N, 3, "P")
        P = np.vstack([start_vars[None, :], P_vars])
        if options.variable_scaling:
            # SNOPT sees O(1) states (m and rad are 20-100 times smaller than the other variables).
            bounds = scenario.pad_region.bounds
            state_scale = 0.5 * float(max(bounds[2] - bounds[0], bounds[3] - bounds[1]))
            for v in P_vars.reshape(-1):
                prog.SetVariableScaling(v, state_scale)
        fast = options.cone == "exact" and options.vectorised and not twist_variables
        for n in range(N):
            if options.cone == "exact":
                if fast:   # xi stays an expression for evaluation; the solver sees the evaluator
                    for k in range(K):
                        u = mechanics.support_wrench(scenario, scenario.pushers[int(pusher_ids[n, k])],
                                                     np.array([P[n][0], P[n][1]], dtype=object), budget * lam[n, k])
                        xi[n, k] = np.array([speed[n, k] * u[0], speed[n, k] * u[1], speed[n, k] * u[2] / re])
                    p_vars = isinstance(p[0, 0], sym.Variable)
                    evaluator = _SegmentResidual(scenario, pusher_ids[n], N, None if p_vars else p[n],
                                                 None if options.free_time else T)
                    inputs = [P[n], P[n + 1], lam[n].reshape(-1), speed[n]]
                    if p_vars:
                        inputs.append(p[n])
                    if options.free_time:
                        inputs.append(np.array([T]))
                    zeros = np.zeros(K + 3)
                    prog.AddConstraint(evaluator, zeros, zeros, np.concatenate(inputs),
                                       description=f"motion cones and dynamics, segment {n}")
                    continue
                exact_cone(n, np.array([P[n][0], P[n][1]], dtype=object))
            step = rate(n)
            for c in range(3):   # Eq. 6d as equality constraints (direct transcription)
                prog.AddConstraint(_as_expression(P[n + 1, c] - P[n, c] - delta * step[c]), 0.0, 0.0)
    else:
        P = [np.array([_as_expression(v) for v in start_vars])]
        for n in range(N):
            if options.cone == "exact":
                exact_cone(n, np.array([P[n][0], P[n][1]], dtype=object))
            P.append(P[-1] + delta * rate(n))   # single shooting: states are rollout expressions
        P = np.array(P, dtype=object)

    if options.cone == "polyhedral":
        model = EdgeModel.build(scenario, pusher_ids[0]) if options.pushers is None else None
        for n in range(N):
            seg_model = model or EdgeModel.build(scenario, pusher_ids[n])
            state_vars, state_map = _state_inputs(options, n, start_vars, P, p, xi, T, N, scale)
            evaluator = _ConeResidual(seg_model, K, len(state_vars), state_map)
            inputs = np.concatenate([state_vars, xi[n].reshape(-1), lam[n].reshape(-1)])
            prog.AddConstraint(evaluator, np.zeros(3 * K), np.zeros(3 * K), inputs,
                               description=f"polyhedral motion cone, segment {n}")

    # State constraints at P_1..P_N (P_0 is the given start): pad region (Eq. 7, 11-12),
    # grasp holds (mechanics.md 2.3), |theta| limit.
    region = scenario.pad_region
    limit = scenario.problem.theta_limit_rad
    psi = relief = relief_box = None
    if options.region == "binary" and not region.is_convex:
        # Eq. 8, per segment rather than per state: psi_{l,n} = 1 puts both ends of segment n
        # (P_n and P_{n+1}) in convex piece l (sum_l psi = 1), by big-M half-planes. A convex
        # piece then holds the whole straight segment, so the pad never cuts a corner. The
        # pieces are the region's overlapping cover (Region.cover): with the disjoint slabs a
        # state would have to lie on the junction line inside both by the margin, which no
        # state can, so no plan could cross a junction. P_0 (given, perhaps on a boundary)
        # carries no margin.
        pieces = region.cover
        psi = prog.NewBinaryVariables(N, len(pieces), "psi")
        corners = np.array([[region.bounds[i], region.bounds[j]] for i in (0, 2) for j in (1, 3)])
        for n in range(N):
            prog.AddLinearEqualityConstraint(np.ones((1, len(pieces))), [1.0], psi[n])
            for end, margin in ((P[n], 0.0 if n == 0 else options.containment_margin_m),
                                (P[n + 1], options.containment_margin_m)):
                for l, (A, b) in enumerate(pieces):
                    # M: the largest violation of piece l's half-planes over the region's bounding box.
                    big_m = np.max(corners @ A.T - b, axis=0) + margin
                    for i in range(len(b)):
                        prog.AddConstraint(_as_expression(A[i, 0] * end[0] + A[i, 1] * end[1] - b[i]
                                                          + margin - big_m[i] * (1 - psi[n, l])), -np.inf, 0.0)
    elif not region.is_convex:
        # The straight segment between two states in a non-convex region can leave it (cut the
        # corner at a junction), so states alone are not enough. Segment n must lie in one piece
        # of the region's overlapping convex cover: a smooth max over pieces of the smooth min of
        # both ends' half-plane slacks (geometry.Region.cover_value), exact up to the smoothing.
        # P_0 is fixed, so segment 0 may only use the pieces that hold the start: `relief`
        # (pinned by set_problem) is 0 for those and COVER_EXCLUDED for the others.
        # This replaces sampled interior points: exact for the segment, and cheap.
        relief = prog.NewContinuousVariables(len(region.cover), "relief")
        relief_box = prog.AddBoundingBoxConstraint(np.zeros(len(region.cover)), np.zeros(len(region.cover)),
                                                   relief)
        # Segment 0: P_0 is in the pieces with relief 0 exactly (it may lie on their boundary,
        # where a margin could not hold), so only P_1 is constrained (as the ends P_1, P_1);
        # the piece is convex.
        margin = np.full(N, options.containment_margin_m)
        if options.transcription:
            inputs = np.concatenate([np.asarray(P[1:, :2]).reshape(-1), relief])
            prog.AddConstraint(_CoverResidual(region, N, options.cover_smoothing_m), margin,
                               np.full(N, np.inf), inputs, description="segments in the pad region's cover")
        else:   # rollout states are expressions: the same function, symbolic
            for n in range(N):
                ends = [P[1][:2], P[1][:2]] if n == 0 else [P[n][:2], P[n + 1][:2]]
                g = region.cover_value(ends, options.cover_smoothing_m, relief if n == 0 else None)
                prog.AddConstraint(_as_expression(g), options.containment_margin_m, np.inf)
    for n in range(1, N + 1):
        x, z, theta = P[n]
        if psi is None and (region.is_convex or options.region == "sigmoid"):
            for g in region.smooth_constraints(x, z, weights.sigmoid_alpha):
                prog.AddConstraint(_as_expression(g), options.containment_margin_m, np.inf)
        prog.AddConstraint(_as_expression(mechanics.grasp_margin(scenario, np.array([x, z], dtype=object))),
                           options.grasp_margin_min, np.inf)
        prog.AddConstraint(_as_expression(theta), -limit, limit)

    # Cost (Eq. 14, corrected signs). Each term is added as one cost per segment (or pair of
    # segments): Drake differentiates an expression with respect to all of its variables, so a
    # single sum over N segments would cost N times more per gradient than its N pieces.
    d = P[N] - goal_vars
    pieces = {"goal": (1.0, [weights.lambda_s * smooth_norm(d[0], d[1], options.goal_smoothing)
                             + weights.lambda_theta * smooth_abs(d[2], options.goal_smoothing)]),
              "path": (weights.lambda_p, [smooth_norm(P[n + 1][0] - P[n][0], P[n + 1][1] - P[n][1],
                                                      options.path_smoothing) for n in range(N)])}
    if options.pushers is None and not options.integer:
        pieces["entropy"] = (weights.lambda_e, [entropy(p[n]) for n in range(N)])
        if N > 1:
            pieces["kl"] = (weights.lambda_kl, [kl_divergence(p[n + 1], p[n]) for n in range(N - 1)])
    elif options.pushers is None and options.integer and N > 1:
        # Number of switches between consecutive one-hot p (replaces KL for binary p).
        pieces["switches"] = (weights.lambda_kl, [1 - p[n + 1] @ p[n] for n in range(N - 1)])
    terms = {name: weight * sum(parts) for name, (weight, parts) in pieces.items()}
    for name, (weight, parts) in pieces.items():
        if weight == 0:
            continue
        for part in parts:
            if not weights_zero(part):
                prog.AddCost(_as_expression(weight * part))

    program = Program(prog=prog, scenario=scenario, options=options, num_steps=N, pusher_ids=pusher_ids,
                      xi=xi, lam=lam, p=p, P=P, T=T, start=start_vars, goal=goal_vars, terms=terms,
                      scale=scale, start_box=start_box, goal_box=goal_box, speed=speed, psi=psi,
                      relief_box=relief_box, carried=carried, pairs=pairs)
    return program


def weights_zero(expression) -> bool:
    return isinstance(expression, (int, float)) and expression == 0


def _state_inputs(options: Options, n: int, start_vars, P, p, xi, T, N, scale):
    """Variables defining s_n = P_n[:2] and the map values -> (s, ds/dvalues)."""
    if options.transcription or n == 0:
        variables = np.array([P[n][0], P[n][1]]) if options.transcription else start_vars[:2]
        return variables, lambda values: (values, np.eye(2))
    # Single shooting: s_n = s_0 + delta * sum_{j<n} sum_k p_jk xi_jk[:2] / scale[:2].
    K = xi.shape[1]
    fixed_p = not isinstance(p[0, 0], sym.Variable)
    pieces = [start_vars[:2], xi[:n, :, :2].reshape(-1)]
    if not fixed_p:
        pieces.append(p[:n].reshape(-1))
    free_time = not isinstance(T, (float, int))
    if free_time:
        pieces.append(np.array([T]))
    variables = np.concatenate(pieces)
    count = n * K
    inv = 1.0 / scale[:2]
    horizon = None if free_time else float(T)
    p_const = None if not fixed_p else np.asarray(p[:n], dtype=float).reshape(count)

    def state_map(values):
        xz = values[2:2 + 2 * count].reshape(count, 2) * inv
        offset = 2 + 2 * count
        if fixed_p:
            probs = p_const
        else:
            probs = values[offset:offset + count]
            offset += count
        t = values[offset] if free_time else horizon
        step = t / N
        blended = probs @ xz                                   # sum p xi (2,)
        s = values[:2] + step * blended
        jac = np.zeros((2, len(values)))
        jac[:, :2] = np.eye(2)
        # d s / d xi_jk[c] = step * p_jk * inv[c]
        jac[0, 2:2 + 2 * count:2] = step * probs * inv[0]
        jac[1, 3:3 + 2 * count:2] = step * probs * inv[1]
        if not fixed_p:
            jac[:, 2 + 2 * count:2 + 3 * count] = step * xz.T
        if free_time:
            jac[:, -1] = blended / N
        return s, jac

    return variables, state_map


def program_key(scenario: Scenario, options: Options) -> str:
    """A cache key: everything but the start and goal, which Program.set_problem changes."""
    data = scenario.to_dict()
    data["problem"] = {key: value for key, value in data["problem"].items() if key not in ("start", "goal")}
    return json.dumps([data, dataclasses.asdict(options)], sort_keys=True, default=list)
