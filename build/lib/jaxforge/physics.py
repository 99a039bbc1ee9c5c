"""The SPH right-hand side as small pure functions, each testable on its own.

Neighbours come as a dense jax-md list ``idx`` of shape ``(N, K)``; slots holding ``N`` are padding.
All pair arrays are ``(N, K, ...)`` and are zero on padding slots.

Each pair term is written once, elementwise on per-component arrays, and has two drivers: the functions of
:class:`Pairs` evaluate it on whole ``(N, K)`` arrays (one term at a time, for the energy accounting and the
tests), and :func:`momentum_sum` and :func:`rate_sums`, which the step uses, evaluate all terms of a pass over
pairs one neighbour slot at a time and accumulate them (:func:`symmetric_slot_sum`, whose reverse mode uses
the symmetry of the neighbour list instead of scattering).
"""

from __future__ import annotations

import functools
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


def _separation(x_a, x_b, valid):
    """``r_ab = x_a - x_b`` per component and the distance ``r`` from the components of ``x_a`` and ``x_b`` (any
    matching shapes), zero where not ``valid``."""
    rij = [jnp.where(valid, a - b, 0.0) for a, b in zip(x_a, x_b)]
    return rij, safe_sqrt(sum(c * c for c in rij))


def _kernel_terms(kernel, rij, r, valid, h, with_w: bool = True):
    """``W`` (``None`` unless ``with_w``) and ``grad_a W`` per component at the separation ``rij``, ``r``."""
    w = jnp.where(valid, kernel.w(r, h, len(rij)), 0.0) if with_w else None
    dw_r = safe_div(jnp.where(valid, kernel.dw(r, h, len(rij)), 0.0), r)
    return w, [dw_r * c for c in rij]


def _geometry(kernel, x_a, x_b, valid, h, with_w: bool = True):
    """``r_ab`` per component, ``r``, ``W`` (``None`` unless ``with_w``) and ``grad_a W`` per component from
    the components of ``x_a`` and ``x_b`` (any matching shapes), zero where not ``valid``."""
    rij, r = _separation(x_a, x_b, valid)
    return (rij, r, *_kernel_terms(kernel, rij, r, valid, h, with_w))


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


def _slot_scan(idx, add, init, table, remat=False):
    """``add(acc, b_k, valid_k)`` folded over the neighbour slots ``k`` from ``init``, ``b_k`` being ``table`` at
    slot ``k``'s neighbour (particle 0 on padding); slots that are padding for every particle are skipped.
    ``remat``: reverse mode recomputes each slot (its gathers included) instead of storing its terms."""
    n = idx.shape[0]
    cols = idx.T
    leaves, tree = jax.tree_util.tree_flatten(table)

    def one(acc, slot):
        col, used = slot

        def run(acc):
            valid = col < n
            return add(acc, jax.tree_util.tree_unflatten(tree, _gather(leaves, jnp.where(valid, col, 0))), valid)

        return lax.cond(used, run, lambda acc: acc, acc), None

    return lax.scan(jax.checkpoint(one) if remat else one, init, (cols, jnp.any(cols < n, 1)))[0]


def _tree_add(a, b):
    return jax.tree_util.tree_map(jnp.add, a, b)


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
    add = lambda acc, b, valid: _tree_add(acc, body(b, valid))  # noqa: E731
    return checkpoint_name(_slot_scan(idx, add, init, table, remat=True), PAIR_SUMS)


def symmetric_slot_sum(idx, pair, init, table, shared):
    """``init + sum_k pair(table, b_k, r_k, dist_k, valid_k, shared)[0]``: :func:`slot_sum` of a pair term on a
    symmetric neighbour list (``b`` is in row ``a`` iff ``a`` is in row ``b``, as in jax-md's lists), with a
    reverse mode that needs no scatter.

    ``pair(a, b, r_ab, r, valid, s)`` is an explicit function of the particles' own data ``a`` (``table``,
    whose entry ``"x"`` holds the position components), their neighbours' ``b`` (as in :func:`slot_sum`),
    the separation ``r_ab = x_a - x_b`` per component and the distance (zero on padding), and the pytree
    ``shared`` of arrays common to all pairs (traced parameters); it has no traced arrays in its closure. It
    returns the pair's term in ``a``'s sum and its term in ``b``'s sum, ``pair`` with the roles swapped
    (``r_ab -> -r_ab``), both built from the same intermediates.

    Reverse mode is a slot scan with gathers only: the cotangent that ``a``'s data receive from ``b``'s sum
    is taken at ``a``, whose row holds ``b``, through the second term, where plain reverse mode would
    scatter it from row ``b`` (several times slower on CPU). Summed over the list the second terms repeat
    the first, so the shared arrays' cotangent is half that of both. Being a custom VJP, it has no forward
    mode (``jax.jvp``).
    """
    return checkpoint_name(_symmetric_slot_sum(pair, idx, init, table, shared), PAIR_SUMS)


@functools.partial(jax.custom_vjp, nondiff_argnums=(0,))
def _symmetric_slot_sum(pair, idx, init, table, shared):
    def add(acc, b, valid):
        rij, r = _separation(table["x"], b["x"], valid)
        return _tree_add(acc, pair(table, b, rij, r, valid, shared)[0])

    return _slot_scan(idx, add, init, table)


def _symmetric_slot_sum_fwd(pair, idx, init, table, shared):
    return _symmetric_slot_sum(pair, idx, init, table, shared), (idx, table, shared)


def _symmetric_slot_sum_bwd(pair, res, ct):
    idx, table, shared = res
    s_leaves, s_tree = jax.tree_util.tree_flatten(shared)
    inexact = [jnp.issubdtype(jnp.result_type(s), jnp.inexact) for s in s_leaves]

    def with_shared(floats):
        it = iter(floats)
        return jax.tree_util.tree_unflatten(s_tree, [next(it) if f else s for s, f in zip(s_leaves, inexact)])

    floats = [s for s, f in zip(s_leaves, inexact) if f]

    def add(acc, b, valid):
        def terms(a, fl):
            rij, r = _separation(a["x"], b["data"]["x"], valid)
            return pair(a, b["data"], rij, r, valid, with_shared(fl))

        _, pullback = jax.vjp(terms, table, floats)
        return _tree_add(acc, pullback((ct, b["ct"])))

    zeros = jax.tree_util.tree_map(jnp.zeros_like, (table, floats))
    d_table, d_floats = _slot_scan(idx, add, zeros, {"data": table, "ct": ct})
    it = iter(d_floats)
    d_shared = jax.tree_util.tree_unflatten(s_tree, [0.5 * next(it) if f else None for f in inexact])
    return None, ct, d_table, d_shared


_symmetric_slot_sum.defvjp(_symmetric_slot_sum_fwd, _symmetric_slot_sum_bwd)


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


def rate_sums(kernel, x, idx, h, v, mass, volume, correction: bool = False, min_det: float = 0.1, moment_inverse=None):
    """``(L, drho/dt)`` of :func:`velocity_gradient` and :func:`continuity` on the geometry of :func:`pairs`,
    in one pass slot by slot (:func:`symmetric_slot_sum`: ``idx`` is a symmetric list); ``correction=True`` returns ``L`` times
    :func:`gradient_correction`, whose moment matrix is summed in the same pass unless its inverse at ``x`` is
    given as ``moment_inverse`` ``(N, dim, dim)`` (the one :func:`stress_correction` transposes)."""
    n, dim = x.shape
    inline = correction and moment_inverse is None

    def pair(a, b, rij, r, valid, s):
        _, g = _kernel_terms(kernel, rij, r, valid, s["h"], with_w=False)
        dv = [v_b - v_a for v_b, v_a in zip(b["v"], a["v"])]

        def term(nbr):
            # Swapping the roles negates both dv and g: the other particle's term has the same products.
            vb = nbr["volume"] * valid
            out = {"L": _outer_terms(vb, dv, g), "div": _divergence_term(nbr["mass"] * valid, dv, g)}
            if inline:
                out["M"] = _outer_terms(vb, [-c for c in rij], g)
            return out

        return term(b), term(a)

    zero = jnp.zeros(n, x.dtype)
    init = {"L": [[zero] * dim for _ in range(dim)], "div": zero}
    if inline:
        init["M"] = [[zero] * dim for _ in range(dim)]
    table = {"x": _columns(x), "v": _columns(v), "volume": volume, "mass": mass}
    sums = symmetric_slot_sum(idx, pair, init, table, {"h": h})
    L = _matrix(sums["L"])
    if inline:
        L = L @ _inverse_or_identity(_matrix(sums["M"]), min_det)
    elif correction:
        L = L @ moment_inverse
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


def moment_sum(kernel, x, idx, h, volume):
    """The moment matrix ``M_a = sum_b V_b (x_b - x_a) (x) grad_a W_ab`` of :func:`gradient_correction`
    ``(N, dim, dim)``, summed slot by slot (:func:`symmetric_slot_sum`: ``idx`` is a symmetric list)."""
    n, dim = x.shape

    def pair(a, b, rij, r, valid, s):
        _, g = _kernel_terms(kernel, rij, r, valid, s["h"], with_w=False)
        # Swapping the roles negates both r_ab and g: the other particle's term has the same products.
        return tuple(_outer_terms(nbr["volume"] * valid, [-c for c in rij], g) for nbr in (b, a))

    init = [[jnp.zeros(n, x.dtype)] * dim for _ in range(dim)]
    return _matrix(symmetric_slot_sum(idx, pair, init, {"x": _columns(x), "volume": volume}, {"h": h}))


def stress_correction(M, min_det: float = 0.1):
    """``M_a^-T`` ``(N, dim, dim)`` for :func:`momentum_sum`'s ``correction`` from the moment matrices ``M``
    (:func:`moment_sum`); the identity where ``det M_a <= min_det``."""
    return jnp.swapaxes(_inverse_or_identity(M, min_det), -1, -2)


def momentum_sum(kernel, x, idx, h, mass, rho, sigma, terms=(), correction=None):
    """:func:`momentum` on the geometry of :func:`pairs`, summed slot by slot (:func:`symmetric_slot_sum`: ``idx``
    is a symmetric list), with the pair terms ``terms`` added to each pair's bracket in their order.

    ``terms`` is a sequence of ``(term, table, shared)``: a :class:`jaxforge.terms.PairForce` with the
    per-particle arrays and shared scalars its ``particle_data`` returned. The kernel value ``W`` is evaluated
    only when a term needs it.

    ``correction`` ``(N, dim, dim)`` (:func:`stress_correction`) replaces each particle's ``sigma_a / rho_a^2``
    by ``sigma_a / rho_a^2 M_a^-T``: every pair's stress term then uses both particles' corrected kernel
    gradients (Bonet & Lok 1999). The pair force stays antisymmetric, so momentum is conserved. Without it, a
    uniform stress is carried across a plane as ``sigma M``, and columns of particles with cut-off kernels (at
    a free surface) carry less than their share.
    """
    n, dim = x.shape
    T = sigma / (rho**2)[:, None, None]
    A = _entries(T if correction is None else T @ correction)
    objects = [term for term, _, _ in terms]
    table = {"x": _columns(x), "A": A, "mass": mass, "terms": [tb for _, tb, _ in terms]}
    shared = {"h": h, "terms": [sh for _, _, sh in terms]}
    needs_w = any(term.needs_w for term in objects)

    def pair(a, b, rij, r, valid, s):
        w, g = _kernel_terms(kernel, rij, r, valid, s["h"], with_w=needs_w)
        own, nbr = a["terms"], b["terms"]
        per_pair = [t.pair(own[k], nbr[k], rij, r, w, valid, s["terms"][k], s["h"]) for k, t in enumerate(objects)]
        bracket = []
        for i in range(dim):
            t = sum((a["A"][i][k] + b["A"][i][k]) * g[k] for k in range(dim))
            for k, term in enumerate(objects):
                t = term.add(t, i, per_pair[k], g, own[k], nbr[k])
            bracket.append(t)
        # Swapping the roles negates g and keeps the terms' pair data: the other particle's term is -m_a times
        # the same bracket.
        return tuple([m * valid * t for t in bracket] for m in (b["mass"], -a["mass"]))

    return jnp.stack(symmetric_slot_sum(idx, pair, [jnp.zeros(n, x.dtype)] * dim, table, shared), -1)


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
