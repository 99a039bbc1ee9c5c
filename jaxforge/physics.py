"""The SPH right-hand side as small pure functions, each testable on its own.

Neighbours come as a dense jax-md list ``idx`` of shape ``(N, K)``; slots holding ``N`` are padding.
All pair arrays are ``(N, K, ...)`` and are zero on padding slots.

Each pair term is written once, elementwise on per-component arrays, and has two drivers: the functions of
:class:`Pairs` evaluate it on whole ``(N, K)`` arrays (one term at a time, for the energy accounting and the
tests), and :func:`momentum_sum` and :func:`rate_sums`, which the step uses, evaluate all terms of a pass over
pairs one neighbour slot at a time and accumulate them (:func:`slot_sum`).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import lax
from jax.ad_checkpoint import checkpoint_name

from jaxforge.safe import safe_div, safe_sqrt

PAIR_SUMS = "pair_sums"  # checkpoint name of the per-particle results of :func:`slot_sum`


class Pairs(NamedTuple):
    """Pair geometry: neighbour index ``j`` (padding mapped to 0), ``valid`` mask, ``r_ab = x_a - x_b``,
    distance ``r``, kernel value ``w`` and gradient ``grad_w`` (with respect to ``x_a``)."""

    j: jnp.ndarray
    valid: jnp.ndarray
    rij: jnp.ndarray
    r: jnp.ndarray
    w: jnp.ndarray
    grad_w: jnp.ndarray


def _columns(a):
    """The components ``a[:, i]`` of an ``(N, dim)`` array as a list: pair terms are built from ``(N, K)``
    arrays, one per component, which XLA fuses into single passes over the neighbour slots (batched
    ``einsum`` over the short component axes and gathers of whole rows are several times slower on CPU)."""
    return [a[:, i] for i in range(a.shape[1])]


def _geometry(kernel, x_a, x_b, valid, h, with_w: bool = True):
    """``r_ab`` per component, ``r``, ``W`` (``None`` unless ``with_w``) and ``grad_a W`` per component from
    the components of ``x_a`` and ``x_b`` (any matching shapes), zero where not ``valid``."""
    rij = [jnp.where(valid, a - b, 0.0) for a, b in zip(x_a, x_b)]
    r = safe_sqrt(sum(c * c for c in rij))
    w = jnp.where(valid, kernel.w(r, h, len(rij)), 0.0) if with_w else None
    dw_r = safe_div(jnp.where(valid, kernel.dw(r, h, len(rij)), 0.0), r)
    return rij, r, w, [dw_r * c for c in rij]


def pairs(kernel, x, idx, h) -> Pairs:
    """Distances and kernel terms for every neighbour slot."""
    n = x.shape[0]
    valid = idx < n
    j = jnp.where(valid, idx, 0)
    cols = _columns(x)
    rij, r, w, g = _geometry(kernel, [xa[:, None] for xa in cols], [xa[j] for xa in cols], valid, h)
    return Pairs(j, valid, jnp.stack(rij, -1), r, w, jnp.stack(g, -1))


@jax.custom_vjp
def _gather(cols, j):
    """``[c[j] for c in cols]`` for ``(N,)`` arrays ``cols``."""
    return [c[j] for c in cols]


def _gather_fwd(cols, j):
    return _gather(cols, j), (j, [jnp.zeros((0,), c.dtype) for c in cols], cols[0].shape[0])


def _gather_bwd(res, cts):
    # The cotangents are scattered back as the rows of one (N, len(cols)) array: one scatter of rows costs
    # about what two scatters of single values cost.
    j, dtypes, n = res
    table = jnp.zeros((n, len(cts)), jnp.result_type(*cts)).at[j].add(jnp.stack(cts, -1))
    return [table[:, i].astype(d.dtype) for i, d in enumerate(dtypes)], None


_gather.defvjp(_gather_fwd, _gather_bwd)


def slot_sum(idx, body, init, table):
    """``init + sum_k body(b_k, valid_k)`` over the neighbour slots ``k`` (the columns of ``idx``), where
    ``table`` is a pytree of per-particle ``(N,)`` arrays, ``b_k`` the same pytree at slot ``k``'s neighbour of
    every particle (particle 0 on padding), ``valid_k`` false on padding, and ``body`` returns a pytree of
    per-particle arrays like ``init``.

    The slots are a ``lax.scan`` over the columns, so one slot's gathers and pair terms fuse into a single pass
    over the particles and only the per-particle sums are carried; on ``(N, K)`` arrays XLA writes the
    gathered operands and the pair terms to memory between its passes and reads them back. A slot that is
    padding for every particle is skipped: jax-md packs each row's neighbours first, so the list's spare
    capacity costs nothing. Reverse mode recomputes each slot from its inputs rather than storing its terms.
    The sums are named :data:`PAIR_SUMS` for ``jax.checkpoint`` policies.
    """
    n = idx.shape[0]
    cols = idx.T
    leaves, tree = jax.tree_util.tree_flatten(table)

    @jax.checkpoint
    def one(acc, slot):
        col, used = slot

        def add(acc):
            valid = col < n
            b = jax.tree_util.tree_unflatten(tree, _gather(leaves, jnp.where(valid, col, 0)))
            return jax.tree_util.tree_map(jnp.add, acc, body(b, valid))

        return lax.cond(used, add, lambda acc: acc, acc), None

    return checkpoint_name(lax.scan(one, init, (cols, jnp.any(cols < n, 1)))[0], PAIR_SUMS)


def _pair_diff(p: Pairs, v):
    """``v_b - v_a`` per component, each ``(N, K)``."""
    return [va[p.j] - va[:, None] for va in _columns(v)]


def _grad_columns(p: Pairs):
    return [p.grad_w[..., i] for i in range(p.grad_w.shape[-1])]


def _outer_terms(vb, d, g):
    """Per pair, ``V_b d_i g_j`` as rows of component arrays."""
    return [[vb * di * gj for gj in g] for di in d]


def _divergence_term(mb, dv, g):
    """Per pair, ``m_b (v_b - v_a) . grad_a W_ab``."""
    return mb * sum(dvi * gi for dvi, gi in zip(dv, g))


def _matrix(rows):
    """``(N, dim, dim)`` from rows of ``(N,)`` component arrays."""
    return jnp.stack([jnp.stack(row, -1) for row in rows], -2)


def _summed(rows):
    return [[jnp.sum(t, 1) for t in row] for row in rows]


def velocity_gradient(p: Pairs, v, volume):
    """``L_a = sum_b V_b (v_b - v_a) (x) grad_a W_ab``, shape ``(N, dim, dim)``, ``L_ij = dv_i/dx_j``."""
    vb = volume[p.j] * p.valid
    return _matrix(_summed(_outer_terms(vb, _pair_diff(p, v), _grad_columns(p))))


def _inverse_or_identity(m, min_det):
    eye = jnp.eye(m.shape[-1], dtype=m.dtype)
    ok = (jnp.linalg.det(m) > min_det)[:, None, None]
    return jnp.where(ok, jnp.linalg.inv(jnp.where(ok, m, eye)), eye)


def gradient_correction(p: Pairs, volume, min_det: float = 0.1):
    """Inverse of ``M_a = sum_b V_b (x_b - x_a) (x) grad_a W_ab`` (the identity in a full neighbourhood),
    shape ``(N, dim, dim)``: ``L_a M_a^-1`` is exact for a linear velocity field (Bonet & Lok 1999).
    Where ``det M_a <= min_det`` (a particle with too few neighbours) the identity is returned instead."""
    vb = volume[p.j] * p.valid
    r_ba = [-p.rij[..., i] for i in range(p.rij.shape[-1])]
    return _inverse_or_identity(_matrix(_summed(_outer_terms(vb, r_ba, _grad_columns(p)))), min_det)


def continuity(p: Pairs, v, mass):
    """Paper eq. (3): ``drho_a/dt = sum_b m_b (v_a - v_b) . grad_a W_ab``."""
    return -jnp.sum(_divergence_term(mass[p.j] * p.valid, _pair_diff(p, v), _grad_columns(p)), 1)


def rate_sums(kernel, x, idx, h, v, mass, volume, correction: bool = False, min_det: float = 0.1):
    """``(L, drho/dt)`` of :func:`velocity_gradient` and :func:`continuity` on the geometry of :func:`pairs`,
    in one pass slot by slot (:func:`slot_sum`); ``correction=True`` returns ``L`` times
    :func:`gradient_correction`, whose moment matrix is summed in the same pass."""
    n, dim = x.shape
    xs, vs = _columns(x), _columns(v)

    def body(b, valid):
        rij, _, _, g = _geometry(kernel, xs, b["x"], valid, h, with_w=False)
        dv = [v_b - v_a for v_b, v_a in zip(b["v"], vs)]
        vb = b["volume"] * valid
        out = {"L": _outer_terms(vb, dv, g), "div": _divergence_term(b["mass"] * valid, dv, g)}
        if correction:
            out["M"] = _outer_terms(vb, [-c for c in rij], g)
        return out

    zero = jnp.zeros(n, x.dtype)
    init = {"L": [[zero] * dim for _ in range(dim)], "div": zero}
    if correction:
        init["M"] = [[zero] * dim for _ in range(dim)]
    sums = slot_sum(idx, body, init, {"x": xs, "v": vs, "volume": volume, "mass": mass})
    L = _matrix(sums["L"])
    if correction:
        L = L @ _inverse_or_identity(_matrix(sums["M"]), min_det)
    return L, -sums["div"]


def stress(S, P):
    """Paper eq. (8): ``sigma = -P I + S`` (in-plane components in 2D)."""
    eye = jnp.eye(S.shape[-1], dtype=S.dtype)
    return S - P[:, None, None] * eye


def _viscosity_term(dv, rij, r, c_a, c_b, rho_a, rho_b, valid, h, alpha, beta):
    """Per pair, Monaghan's ``Pi_ab`` from ``v_b - v_a`` and ``r_ab`` per component."""
    vr = -sum(dvi * ri for dvi, ri in zip(dv, rij))
    mu = h * vr / (r**2 + 0.01 * h**2)
    c_ab = 0.5 * (c_a + c_b)
    rho_ab = 0.5 * (rho_a + rho_b)
    pi = (-alpha * c_ab * mu + beta * mu**2) / rho_ab
    return jnp.where(valid & (vr < 0.0), pi, 0.0)


def artificial_viscosity(p: Pairs, v, rho, c, h, alpha, beta):
    """Monaghan's ``Pi_ab`` (>= 0), acting only between approaching particles."""
    rij = [p.rij[..., i] for i in range(p.rij.shape[-1])]
    return _viscosity_term(
        _pair_diff(p, v), rij, p.r, c[:, None], c[p.j], rho[:, None], rho[p.j], p.valid, h, alpha, beta
    )


@jax.custom_jvp
def positive_part(sigma):
    """Symmetric-matrix positive part ``sum_i max(l_i, 0) e_i e_i^T`` over the last two axes.

    Its derivative is the Daleckii-Krein divided difference, finite at repeated eigenvalues (where
    differentiating ``eigh`` directly gives NaN).
    """
    lam, vec = jnp.linalg.eigh(sigma)
    return jnp.einsum("...ik,...k,...jk->...ij", vec, jnp.maximum(lam, 0.0), vec)


@positive_part.defjvp
def _positive_part_jvp(primals, tangents):
    (sigma,), (dsigma,) = primals, tangents
    lam, vec = jnp.linalg.eigh(sigma)
    f = jnp.maximum(lam, 0.0)
    df = (lam > 0.0).astype(lam.dtype)
    li, lj = lam[..., :, None], lam[..., None, :]
    gap = li - lj
    scale = jnp.maximum(jnp.abs(li), jnp.abs(lj))
    distinct = jnp.abs(gap) > 1e-6 * scale
    divided = safe_div(f[..., :, None] - f[..., None, :], jnp.where(distinct, gap, 0.0))
    same = 0.5 * (df[..., :, None] + df[..., None, :])
    g = jnp.where(distinct, divided, same)
    dsig_eig = jnp.einsum("...ki,...kl,...lj->...ij", vec, dsigma, vec)
    out_t = jnp.einsum("...ik,...kl,...jl->...ij", vec, g * dsig_eig, vec)
    out = jnp.einsum("...ik,...k,...jk->...ij", vec, f, vec)
    return out, out_t


def artificial_stress(sigma, rho, eps):
    """Gray et al. (2001) artificial stress ``R_a = -eps * positive_part(sigma_a) / rho_a^2``."""
    return -eps * positive_part(sigma) / (rho**2)[:, None, None]


def _entries(T):
    """The entries ``T[..., i, k]`` of a ``(..., dim, dim)`` array as rows of ``(...)`` arrays."""
    return [[T[..., i, k] for k in range(T.shape[-1])] for i in range(T.shape[-2])]


def _at(rows, j):
    return [[t[j] for t in row] for row in rows]


def _momentum_terms(mb, A_a, A_b, g, pi=None, R_a=None, R_b=None, fn=None):
    """Per pair and component ``i``: ``m_b ((A_a + A_b)_ik g_k - Pi g_i + f^n (R_a + R_b)_ik g_k)``, the
    matrices given as rows of component arrays."""
    dim = len(g)
    out = []
    for i in range(dim):
        t = sum((A_a[i][k] + A_b[i][k]) * g[k] for k in range(dim))
        if pi is not None:
            t = t - pi * g[i]
        if R_a is not None:
            t = t + fn * sum((R_a[i][k] + R_b[i][k]) * g[k] for k in range(dim))
        out.append(mb * t)
    return out


def momentum(p: Pairs, mass, rho, sigma, pi=None, R=None, fn=None):
    """Paper eq. (7) in SPH form:
    ``dv_a/dt = sum_b m_b (sigma_a/rho_a^2 + sigma_b/rho_b^2 - Pi_ab I + f_ab^n (R_a + R_b)) . grad_a W_ab``.
    ``pi`` (artificial viscosity) and ``R`` with ``fn`` (artificial stress) are optional.
    """
    A = _entries(sigma / (rho**2)[:, None, None])
    R = None if R is None else _entries(R)
    own = [[a[:, None] for a in row] for row in A]
    R_own = None if R is None else [[a[:, None] for a in row] for row in R]
    R_nbr = None if R is None else _at(R, p.j)
    terms = _momentum_terms(mass[p.j] * p.valid, own, _at(A, p.j), _grad_columns(p), pi, R_own, R_nbr, fn)
    return jnp.stack([jnp.sum(t, 1) for t in terms], -1)


def momentum_sum(kernel, x, idx, h, mass, rho, sigma, viscosity=None, art_stress=None):
    """:func:`momentum` on the geometry of :func:`pairs`, summed slot by slot (:func:`slot_sum`).

    ``viscosity=(v, c, alpha, beta)`` adds :func:`artificial_viscosity` with velocities ``v`` and sound speeds
    ``c``; ``art_stress=(R, w_dx, n)`` adds the artificial stress ``R`` with ``f_ab^n = (W_ab / w_dx)^n``. The
    kernel value ``W`` is evaluated only for the artificial stress.
    """
    n, dim = x.shape
    xs = _columns(x)
    A = _entries(sigma / (rho**2)[:, None, None])
    table = {"x": xs, "A": A, "mass": mass}
    R = None
    if viscosity is not None:
        v, c, alpha, beta = viscosity
        vs = _columns(v)
        table.update(v=vs, c=c, rho=rho)
    if art_stress is not None:
        R, w_dx, art_n = art_stress
        table["R"] = R = _entries(R)

    def body(b, valid):
        rij, r, w, g = _geometry(kernel, xs, b["x"], valid, h, with_w=art_stress is not None)
        pi = fn = None
        if viscosity is not None:
            dv = [v_b - v_a for v_b, v_a in zip(b["v"], vs)]
            pi = _viscosity_term(dv, rij, r, c, b["c"], rho, b["rho"], valid, h, alpha, beta)
        if art_stress is not None:
            fn = (w / w_dx) ** art_n
        return _momentum_terms(b["mass"] * valid, A, b["A"], g, pi, R, b.get("R"), fn)

    return jnp.stack(slot_sum(idx, body, [jnp.zeros(n, x.dtype)] * dim, table), -1)


def jaumann_rate(S, L, G):
    """Paper eq. (9)-(11): ``dS/dt = 2G (eps_dot - tr(eps_dot)/3 I) + Omega S - S Omega``.

    In 2D the stored ``S`` is the in-plane block; its trace carries ``-S_zz``, whose rate
    ``-2G tr(eps_dot)/3`` follows from the same formula.
    """
    # Written out per entry: on (N, dim, dim) arrays XLA's CPU code for the tiny trailing axes (and for their
    # reverse mode) is several times slower.
    dim = S.shape[-1]
    s, l = _entries(S), _entries(L)
    eps = [[0.5 * (l[i][j] + l[j][i]) for j in range(dim)] for i in range(dim)]
    om = [[0.5 * (l[i][j] - l[j][i]) for j in range(dim)] for i in range(dim)]
    tr3 = sum(eps[i][i] for i in range(dim)) / 3.0
    return _matrix(
        [
            [
                2.0 * G * (eps[i][j] - tr3 if i == j else eps[i][j])
                + sum(om[i][k] * s[k][j] for k in range(dim))
                - sum(s[i][k] * om[k][j] for k in range(dim))
                for j in range(dim)
            ]
            for i in range(dim)
        ]
    )


def deviator_norm_sq(S):
    """``S:S`` of the full 3D deviator (2D adds ``S_zz^2 = trace(S)^2``)."""
    s = _entries(S)
    ss = sum(t * t for row in s for t in row)
    if S.shape[-1] == 2:
        ss = ss + (s[0][0] + s[1][1]) ** 2
    return ss


def von_mises(S):
    """Von Mises equivalent stress ``sqrt(3/2 S:S)`` (plane strain includes ``S_zz``)."""
    return safe_sqrt(1.5 * deviator_norm_sq(S))


def radial_return(S_trial, eps_p, G, sigma_y, H):
    """Wilkins radial return with linear isotropic hardening, paper eqs. (14)-(17).

    Returns ``(S, eps_p)``; a yielding particle lands on ``sigma_y + H * eps_p`` (the updated plastic strain).
    """
    sbar = von_mises(S_trial)
    yield_stress = sigma_y + H * eps_p
    d_eps = jnp.maximum(sbar - yield_stress, 0.0) / (3.0 * G + H)
    alpha = 1.0 - safe_div(3.0 * G * d_eps, sbar)
    return S_trial * alpha[:, None, None], eps_p + d_eps
