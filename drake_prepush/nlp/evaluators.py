"""Python constraint evaluators of the NLP with their own exact Jacobians (no finite differences).

The polyhedral cone needs the closed-form edge solve (`mechanics.solve_edges`), so it is an evaluator
over the precomputed `EdgeModel` (`edge_twists_and_jacobian`, vectorised over pushers and edges, with its
analytic derivative). The cover constraint of a non-convex region is one vectorised evaluator over every
segment (`CoverResidual`). Both are called hundreds of times per solve.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake import symbolic as sym
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff

from drake_prepush import mechanics
from drake_prepush.nlp.options import Options
from drake_prepush.scenario import Scenario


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

    The same closed form as mechanics.solve_edges (a_+ root, docs/mechanics.md),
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


class Evaluator:
    """A Python constraint evaluator with its own exact Jacobian: subclasses define
    values_and_jacobian(x) -> (values, d values / d x); called with AutoDiffXd inputs (as SNOPT
    does) it chains that Jacobian with the inputs' gradients, with floats it returns the values."""

    def __call__(self, x):
        if x.dtype == object:
            value, jac = self.values_and_jacobian(ExtractValue(x).reshape(-1))
            return InitializeAutoDiff(value, jac @ ExtractGradient(x))
        return self.values_and_jacobian(np.asarray(x, dtype=float))[0]


class ConeResidual(Evaluator):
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



class CoverResidual(Evaluator):
    """Evaluator of the cover constraint of every segment at once (Region.cover_value), with its Jacobian.

    Inputs: (x, z) of P_1..P_N (2N), then the L reliefs. Outputs: g_n (N,),
    segment 0 through the ends (P_1, P_1) with the reliefs (P_0 is pinned, see
    program.region_constraints), segment n >= 1 through (P_n, P_{n+1}). Numerically the symbolic
    cover_value of the same ends; one vectorised call instead of N symbolic trees.
    """

    def __init__(self, region, num_steps: int, smoothing: float):
        self.region, self.N, self.smoothing = region, num_steps, smoothing
        self.L = len(region.planning_cover)      # the pieces its tables hold (as many as region.cover)
        N = num_steps
        # Rows of the (N, 2) input positions at each segment's two ends: (P_1, P_1), then (P_n, P_n+1).
        self._ends = np.stack([np.r_[0, np.arange(N - 1)], np.arange(N)], axis=1)
        self._rows = np.arange(1, N)[:, None]
        self._columns = 2 * self._rows + np.arange(2)[None, :]          # x, z of P_{n+1} (input n)

    def values_and_jacobian(self, x: np.ndarray):
        N, L = self.N, self.L
        xz = x[:2 * N].reshape(N, 2)
        relief = np.zeros((N, L))
        relief[0] = x[2 * N:]
        ends = xz[self._ends]                                          # (N, 2, 2)
        value, d_ends, d_relief = self.region.cover_value_and_gradient(ends, self.smoothing, relief)
        jac = np.zeros((N, 2 * N + L))
        jac[0, 0:2] = d_ends[0, 0] + d_ends[0, 1]
        rows, columns = self._rows, self._columns
        jac[rows, columns - 2] = d_ends[1:, 0]
        jac[rows, columns] = d_ends[1:, 1]
        jac[0, 2 * N:] = d_relief[0]
        return value, jac



class ShootingCoverResidual(Evaluator):
    """`CoverResidual` when the states are not decision variables (single shooting, the variable sets
    without P): each P_n is a function of the steps before it (`state_inputs`), chained here into the
    Jacobian, instead of a symbolic tree over the rolled-out states per segment (whose leaves repeat
    2^depth times: on a held-out star of 8 cover pieces one build took 16 s at N = 5 and its solve did
    not end within minutes).

    Inputs: the variables of P_N's map (`state_inputs(N)`, which hold every earlier state's), then the
    L reliefs. maps: per state P_1..P_N, (the indices of its map's variables in the inputs, its map)."""

    def __init__(self, cover: CoverResidual, maps: list, state_count: int):
        self.cover, self.maps, self.state_count = cover, maps, state_count

    def values_and_jacobian(self, x: np.ndarray):
        N, m = self.cover.N, self.state_count
        xz, d_xz = np.empty((N, 2)), np.zeros((N, 2, m))
        for n, (indices, state_map) in enumerate(self.maps):
            xz[n], d_xz[n][:, indices] = state_map(x[indices])
        value, jac = self.cover.values_and_jacobian(np.concatenate([xz.reshape(-1), x[m:]]))
        chained = np.empty((N, len(x)))
        chained[:, :m] = jac[:, :2 * N] @ d_xz.reshape(2 * N, m)
        chained[:, m:] = jac[:, 2 * N:]
        return value, chained


def state_inputs(options: Options, n: int, start_vars, P, p, xi, T, N, scale):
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
