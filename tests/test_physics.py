"""Unit physics of the constitutive model: EOS, radial return, Jaumann objectivity (2D plane strain and 3D).

Reference values are independent of the code under test: the EOS against the paper's ``P = c0^2 (rho - rho0)``
and the wave speeds of Al 6061 from its moduli; the von Mises stress from the principal stresses of the full 3x3
deviator (``S_zz = -tr S`` in plane strain); the rigid-rotation stress from ``S(t) = R(t) S0 R(t)^T``.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxforge import physics
from jaxforge.kernels import get_kernel
from jaxforge.materials import al6061, p_wave_speed, pressure, sound_speed

DIMS = (2, 3)


def _dtype():
    return jnp.zeros(()).dtype


def _eps():
    return float(jnp.finfo(_dtype()).eps)


def _full_deviator(S):
    """The 3x3 deviator of a 2x2 plane-strain block (``S_zz = -tr S``) or a 3x3 one unchanged."""
    S = np.asarray(S, float)
    if S.shape[-1] == 3:
        return S
    full = np.zeros(S.shape[:-2] + (3, 3))
    full[..., :2, :2] = S
    full[..., 2, 2] = -np.trace(S, axis1=-2, axis2=-1)
    return full


def _von_mises_principal(S):
    """``sqrt(((s1-s2)^2 + (s2-s3)^2 + (s3-s1)^2) / 2)`` from the eigenvalues of the full deviator."""
    s = np.linalg.eigvalsh(_full_deviator(S))
    return np.sqrt(0.5 * ((s[..., 0] - s[..., 1]) ** 2 + (s[..., 1] - s[..., 2]) ** 2 + (s[..., 2] - s[..., 0]) ** 2))


def _random_deviators(dim, n, seed=0):
    """Random symmetric stresses; 3D ones traceless, 2D ones any symmetric in-plane block."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, dim, dim))
    S = 0.5 * (A + np.swapaxes(A, 1, 2))
    if dim == 3:
        S -= np.trace(S, axis1=1, axis2=2)[:, None, None] / 3 * np.eye(3)
    return S


def test_eos_and_wave_speeds():
    m = al6061()
    dt = _dtype()
    rho0, K = jnp.asarray(m.rho0, dt), jnp.asarray(m.K, dt)
    assert float(pressure(rho0, K, rho0)) == 0.0
    rho = jnp.asarray([2600.0, 2700.0, 2750.0, 2800.0], dt)
    expected = 70.0e9 / 2700.0 * (np.asarray(rho, float) - 2700.0)
    assert np.allclose(np.asarray(pressure(rho, K, rho0), float), expected, rtol=10 * _eps(), atol=1e-3 * _eps() * 70e9)
    slope = jax.grad(lambda r: pressure(r, K, rho0))(jnp.asarray(2731.0, dt))
    assert abs(float(slope) - 70.0e9 / 2700.0) < 10 * _eps() * 70.0e9 / 2700.0
    # Al 6061: bulk sound speed c0 = sqrt(K / rho) = 5092 m/s, P-wave c_L = sqrt((K + 4G/3) / rho) = 6266 m/s.
    assert abs(float(sound_speed(K, rho0)) - 5092.0) < 1.0
    assert abs(float(p_wave_speed(K, jnp.asarray(m.G, dt), rho0)) - 6266.0) < 1.0


@pytest.mark.parametrize("dim", DIMS)
def test_von_mises_includes_out_of_plane(dim):
    S = _random_deviators(dim, 64)
    vm = np.asarray(physics.von_mises(jnp.asarray(S, _dtype())), float)
    assert np.allclose(vm, _von_mises_principal(S), rtol=100 * _eps())
    if dim == 2:
        # Equal in-plane normal stresses: no in-plane shear, but S_zz = -2a gives von Mises 3|a|.
        a = 1.7
        vm_zz = float(physics.von_mises(jnp.asarray([[[a, 0.0], [0.0, a]]], _dtype()))[0])
        assert abs(vm_zz - 3.0 * a) < 100 * _eps() * a


@pytest.mark.parametrize("dim", DIMS)
def test_radial_return_lands_on_hardened_yield_surface(dim):
    dt = _dtype()
    G, sigma_y, H = 27.0e9, 55.2e6, 1.67e9  # a large H so that hardening changes the landing point visibly
    n = 200
    S = _random_deviators(dim, n, seed=1)
    rng = np.random.default_rng(2)
    eps_p0 = rng.uniform(0.0, 0.3, n)
    # Scale the trial stresses to 0.2 ... 3 times the current yield stress.
    y0 = sigma_y + H * eps_p0
    S *= (rng.uniform(0.2, 3.0, n) * y0 / _von_mises_principal(S))[:, None, None]
    args = [jnp.asarray(a, dt) for a in (S, eps_p0, np.full(n, G), np.full(n, sigma_y), np.full(n, H))]
    S_new, eps_new = (np.asarray(a, float) for a in physics.radial_return(*args))

    trial_vm = _von_mises_principal(S)
    plastic = trial_vm > y0
    assert 0 < plastic.sum() < n
    # Elastic states are left exactly alone.
    assert np.array_equal(S_new[~plastic], np.asarray(args[0], float)[~plastic])
    assert np.array_equal(eps_new[~plastic], np.asarray(args[1], float)[~plastic])
    # Yielding states land on sigma_y + H eps_p(new), with eps_p increment (trial - Y_old) / (3G + H).
    vm_new = _von_mises_principal(S_new)
    rtol = 100 * _eps()
    assert np.allclose(vm_new[plastic], sigma_y + H * eps_new[plastic], rtol=rtol)
    d_eps = (trial_vm - y0) / (3 * G + H)
    assert np.allclose(eps_new[plastic] - eps_p0[plastic], d_eps[plastic], rtol=1e3 * _eps(), atol=10 * _eps())
    # Radial: the deviator keeps its direction, including S_zz in plane strain.
    ratio = vm_new / trial_vm
    assert np.allclose(_full_deviator(S_new), _full_deviator(S) * ratio[:, None, None], atol=rtol * y0.max())


def _lattice(dim, n, dx):
    g = (np.arange(n) - (n - 1) / 2) * dx
    return np.stack(np.meshgrid(*[g] * dim, indexing="ij"), -1).reshape(-1, dim)


def _neighbors(x, cutoff):
    d = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=-1)
    near = (d < cutoff) & ~np.eye(len(x), dtype=bool)
    idx = np.full((len(x), near.sum(1).max()), len(x), np.int32)
    for a in range(len(x)):
        nb = np.nonzero(near[a])[0]
        idx[a, : nb.size] = nb
    return idx


def _spin(dim, omega):
    """Spin tensor ``Omega`` with ``v = Omega x`` (2D: about z; 3D: about a tilted axis)."""
    if dim == 2:
        return np.array([[0.0, -omega], [omega, 0.0]])
    w = omega * np.array([0.3, -0.5, 0.81]) / np.linalg.norm([0.3, -0.5, 0.81])
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _expm(A):
    vals, vecs = np.linalg.eig(A)
    return np.real(vecs @ np.diag(np.exp(vals)) @ np.linalg.inv(vecs))


DX, H_SPH, OMEGA = 0.01, 0.013, 50.0


@functools.lru_cache(maxsize=None)
def _rotation_kernel(dim):
    """Jitted SPH velocity gradient of a rigid rotation and the stress update of the solver's step."""
    kernel = get_kernel("wendland_c2")
    n = 8
    x0 = _lattice(dim, n, DX)
    idx = jnp.asarray(_neighbors(x0, 2 * H_SPH))
    bulk = np.all(np.abs(x0) <= np.abs(x0).max() - 2 * H_SPH + 1e-12, -1)

    def grad_v(x, Omega):
        p = physics.pairs(kernel, x, idx, jnp.asarray(H_SPH, x.dtype))
        return physics.velocity_gradient(p, x @ Omega.T, jnp.full(x.shape[0], DX**dim, x.dtype))

    def advance(S, eps_p, x0, Omega, R_steps, dt, G, sigma_y, H):
        """``S += dt * jaumann_rate`` then the radial return, as in the solver, along rotated positions."""

        def one(carry, R):
            S, eps_p = carry
            L = grad_v(x0 @ R.T, Omega)
            S = S + dt * physics.jaumann_rate(S, L, G)
            return physics.radial_return(S, eps_p, G, sigma_y, H), None

        return jax.lax.scan(one, (S, eps_p), R_steps)[0]

    return x0, bulk, jax.jit(grad_v), jax.jit(advance)


@pytest.mark.parametrize("dim", DIMS)
def test_jaumann_rate_of_rigid_rotation_is_objective(dim):
    dt = _dtype()
    x0, bulk, grad_v, _ = _rotation_kernel(dim)
    Omega = _spin(dim, OMEGA)
    L = np.asarray(grad_v(jnp.asarray(x0, dt), jnp.asarray(Omega, dt)), float)
    # The SPH gradient of a rigid rotation is a pure spin in the bulk (its symmetric part vanishes).
    assert np.max(np.abs(L[bulk] + np.swapaxes(L[bulk], 1, 2))) < 100 * _eps() * OMEGA
    S0 = _random_deviators(dim, 1, seed=3)[0] * 40e6
    nb = int(bulk.sum())
    S = jnp.asarray(np.broadcast_to(S0, (nb, dim, dim)), dt)
    rate = np.asarray(physics.jaumann_rate(S, jnp.asarray(L[bulk], dt), jnp.full(nb, 27e9, dt)), float)
    full_S, full_rate = _full_deviator(np.broadcast_to(S0, rate.shape)), _full_deviator(rate)
    # d(S:S)/dt = 2 S:dS/dt = 0: the von Mises stress does not change at this instant ...
    scale = np.abs(full_S).max() * np.abs(full_rate).max()
    assert np.max(np.abs(np.einsum("nij,nij->n", full_S, full_rate))) < 1e3 * _eps() * scale
    # ... while the components rotate: dS/dt = Omega_sph S - S Omega_sph, with Omega_sph the SPH spin.
    spin = 0.5 * (L[bulk] - np.swapaxes(L[bulk], 1, 2))
    expected = spin @ S0 - S0 @ spin
    assert np.abs(expected).max() > 0.1 * OMEGA * np.abs(S0).max()
    assert np.allclose(rate, expected, atol=1e3 * _eps() * np.abs(expected).max())


@pytest.mark.parametrize("dim", DIMS)
def test_rigid_rotation_rollout_keeps_von_mises(dim):
    """Many steps of the solver's stress update along a rigidly rotating lattice (0.5 rad in 400 steps).

    Forward Euler on the rotation ``dS/dt = Omega S - S Omega`` multiplies ``|S|`` by ``sqrt(1 + (k w dt)^2)``
    per step for a component turning at rate ``k w`` (``k <= 2``), so after time ``T`` the von Mises stress
    grows by at most ``2 w^2 dt T`` (first order in ``dt``). The test asserts that bound, that halving ``dt``
    halves the drift, and that the stress co-rotates with the body, ``S(T) = R S0 R^T``.
    """
    dt_type = _dtype()
    x0, bulk, grad_v, advance = _rotation_kernel(dim)
    Omega = _spin(dim, OMEGA)
    T = 0.5 / OMEGA
    S0 = _random_deviators(dim, 1, seed=4)[0]
    S0 *= 40e6 / _von_mises_principal(S0)  # below the 55.2 MPa yield stress: elastic throughout
    n = x0.shape[0]
    drifts = []
    for steps in (200, 400):
        step = T / steps
        R_steps = np.stack([_expm(Omega * step * i) for i in range(steps)])
        args = (
            jnp.asarray(np.broadcast_to(S0, (n, dim, dim)), dt_type),
            jnp.zeros(n, dt_type),
            jnp.asarray(x0, dt_type),
            jnp.asarray(Omega, dt_type),
            jnp.asarray(R_steps, dt_type),
            jnp.asarray(step, dt_type),
            *(jnp.full(n, c, dt_type) for c in (27e9, 55.2e6, 1.67e6)),
        )
        S, eps_p = (np.asarray(a, float) for a in advance(*args))
        assert np.all(eps_p[bulk] == 0.0)
        vm = _von_mises_principal(S[bulk])
        drift = np.max(np.abs(vm / 40e6 - 1.0))
        # The SPH spin is the true one times the lattice moment (within 3 %, see test_kernels).
        assert drift < 2 * (1.03 * OMEGA) ** 2 * step * T + 1e3 * _eps()
        drifts.append(drift)
        R = _expm(Omega * T)
        rotated = _full_deviator(R @ S0 @ R.T)
        assert np.max(np.abs(_full_deviator(S[bulk]) - rotated)) < 0.05 * np.abs(_full_deviator(S0)).max()
    assert 1.7 < drifts[0] / drifts[1] < 2.3
