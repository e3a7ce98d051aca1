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
  ``tolerances.speed_limit_mps``, by default the scenario's ``problem.speed_limit_mps`` (0.06 m/s, so a segment of T/N = 2/3 s moves the pad at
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
  c_1, c_2 <= ``tolerances.pusher_force_max`` (a bound on each contact's total, never
  active at the O(1) forces of a push). The solution's "lam" is the canonical
  split `mechanics.edge_pair_split` (in the cone, with the margin).
  There too (``carried_steps``, on by default) the variable is the *carried
  speed* ``w[n, m]`` = p speed (m/s, 0 <= w <= vmax p, linear), so the
  dynamics hold w u rather than p speed u; speed = w / p (p >= floor > 0) is
  an expression and the solution's "speed". Exactly equivalent, and the
  dynamics' degree drops by one.
* ``p[n, m]``: the pusher probabilities of Eq. 9, p >= ``tolerances.probability_floor``,
  sum_m p = 1 (binary with ``integer=True``, for the exact MINLP).
* ``P[n]``, n = 0..N: the states (x m, z m, theta rad), the pad in the object
  frame. With "P" in the variable set they are decision variables tied by the
  dynamics as equality constraints (direct transcription); without, P_1..P_N
  are rollout expressions of the twists (single shooting). P_0 is always a
  variable pinned to the start by a bounding box, and the goal is a pinned
  variable too, so one built program serves every start/goal (`set_problem`).
* ``T``: the total time (s): a variable in [0.08, 2.8] with "T" in the set
  (docs/mechanics.md), else fixed to the scenario's horizon.

Time convention: **delta = T / N**, so N segments last exactly T (docs/mechanics.md
3.2 explains why [P]'s T/(N-1) gives N T/(N-1)). Dynamics (Eq. 6d, relaxed
as in Eq. 9): P_{n+1} = P_n + delta * sum_m p_n^m xi_n^m (xi unscaled).

Constraints: the motion cone of every pusher at every segment, evaluated at
the state the segment starts from (Eq. 6b). By default (``cone="exact"``) it
is the exact force balance on the limit surface (docs/mechanics.md, 2.6,
`mechanics.exact_cone_residuals`): the pusher force sum_k lam_k w_k (lam >= 0
on the friction-cone edges) and gravity are balanced by a support wrench u on
the limit surface, u^T A u = 1, and the scaled twist is speed * (u_f, u_tau / (r e)),
the limit-surface normal. This is the generator form of the exact cone: the
edge forces generate it, as the edge twists generate the polyhedral one.
``cone="polyhedral"`` is the paper's generator form over edge twists,
xi = sum_k lam_k E_k(P_n) (docs/mechanics.md), kept for parity; under gravity
it is far too large (for the floor it spans all of R^3, see mechanics.MotionCone), so
its plans fail the exact check. Further: the grasp holds at every state,
grasp_margin(P_n) >= ``tolerances.grasp_margin_min`` (docs/mechanics.md); |theta| <= the
scenario's limit; the pad stays in the pad region (Eq. 7, 11-12), with a margin
``tolerances.containment_margin_m``:

* convex object: its exact half-planes at every state (a convex region holds
  the straight segment between two of its points);
* non-convex object, ``region="cover"`` (default): every *segment* in one piece
  of the region's overlapping convex cover (`geometry.Region.cover`: runs of
  slabs, so the T's stem runs on into the bar), as one smooth constraint per
  segment, Region.cover_value(P_n, P_{n+1}) >= margin: a smooth max over pieces
  of a smooth min of both ends' half-plane slacks, never looser than the exact
  test, at most ``tolerances.cover_smoothing_m`` / 2 per level of the tree tighter (2 s,
  2e-5 m, for the T and L; tested within 3e-5 m) and exact away from corners.
  States alone would let a straight push cut the corner at a junction; sampled
  interior points (an earlier version: 31 points x 4 sigmoid constraints per
  segment instead of one constraint) still missed the corner between samples. P_0 may lie on the
  boundary: segment 0 is limited to the pieces that hold the start
  (set_problem pins their reliefs). All segments are one vectorised evaluator
  (`evaluators.CoverResidual`), chained through each state's map when the
  states are not variables (`ShootingCoverResidual`);
* ``region="sigmoid"``: also the paper's sigmoid blend of Eq. 11-12 at every
  state, made conservative (Region.smooth_constraints). It is redundant given
  the cover and costs a band 6/alpha wide beside each junction where no state,
  hence no goal, can be (``bench_nlp.py --random-goals``: T and L 95 % reached,
  against 100 % with the cover alone);
* ``region="binary"``: Eq. 8, binary psi per segment with big-M (the MINLP).

Cost (Eq. 14 with the corrected signs of docs/mechanics.md), every term a handle
in ``Program.terms``:

* goal: lambda_s * s(||xz_N - xz_g||) + lambda_theta * s(|theta_N - theta_g|),
  with the smoothing s(r) = sqrt(r^2 + eps^2) - eps, eps = ``tolerances.goal_smoothing``
  (1e-5 by default; s(r) is within eps of r and its slope reaches 0.9 at r = 2 eps,
  so the optimum sits within about 1e-6 of the goal; a plan's reported distance
  is always the exact d of its rounded rollout, computed in plan.make_plan);
* path: lambda_p * sum_n s(||xz_{n+1} - xz_n||) (on (x, z), as [R]; eps =
  ``tolerances.path_smoothing``);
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
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydrake import symbolic as sym
from pydrake.solvers import MathematicalProgram

from drake_prepush import mechanics
from drake_prepush.nlp import blocks
from drake_prepush.nlp.blocks import _as_expression
from drake_prepush.nlp.options import COVER_EXCLUDED, Options
from drake_prepush.scenario import Scenario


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


def resolved_options(scenario: Scenario, options: Options) -> Options:
    """`options` with the scenario's speed limit where its tolerances leave it unset (None)."""
    if options.tolerances.speed_limit_mps is not None:
        return options
    tolerances = dataclasses.replace(options.tolerances, speed_limit_mps=scenario.problem.speed_limit_mps)
    return dataclasses.replace(options, tolerances=tolerances)


def build_program(scenario: Scenario, start=None, goal=None, options: Options | None = None) -> Program:
    """Builds the relaxation (or, with options, the polish / MINLP variants) for one problem size.

    start, goal: (3,) states; default the scenario's. They can be changed later
    with Program.set_problem without rebuilding. The blocks are added in a fixed
    order (variables, forces, twists and p, speeds, states with the cone and the
    dynamics, the polyhedral cone, the region, the state constraints, the costs).
    """
    options = resolved_options(scenario, options or Options())
    with np.errstate(invalid="ignore"):  # numpy flags object arrays of Variables spuriously
        draft = blocks.Draft.new(scenario, options)
        blocks.add_problem_variables(draft, start, goal)
        blocks.add_forces(draft)
        blocks.add_twists_and_probabilities(draft)
        blocks.add_speeds(draft)
        blocks.add_states_and_dynamics(draft)
        blocks.add_polyhedral_cone(draft)
        blocks.add_region(draft)
        blocks.add_state_constraints(draft)
        terms = blocks.add_costs(draft)
    d = draft
    return Program(prog=d.prog, scenario=scenario, options=options, num_steps=d.N, pusher_ids=d.pusher_ids,
                   xi=d.xi, lam=d.lam, p=d.p, P=d.P, T=d.T, start=d.start, goal=d.goal, terms=terms,
                   scale=d.scale, start_box=d.start_box, goal_box=d.goal_box, speed=d.speed, psi=d.psi,
                   relief_box=d.relief_box, carried=d.carried, pairs=d.pairs)


