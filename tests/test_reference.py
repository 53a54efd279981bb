"""Tests for cpsph.problem.reference: cylinder series and the 1-D heat reference."""

import numpy as np
import pytest
from scipy import sparse
from scipy.integrate import solve_ivp

from cpsph.problem.reference import cylinder_series, heat_1d

CYL = dict(radius=1.0, kappa=5.0, T_wall=100.0, T0=0.0)


def radial_mol(r_out, t_out, n, *, radius, kappa, T_wall, T0):
    """Independent radial method of lines for T_t = kappa (T_rr + T_r / r).

    Nodes r_i = i h (i = 0..n, T_n = T_wall);
    interior: T_i' = kappa [r_{i+1/2}(T_{i+1}-T_i) - r_{i-1/2}(T_i-T_{i-1})] / (r_i h^2),
    centre (disk of radius h/2): T_0' = 4 kappa (T_1 - T_0) / h^2.
    """
    h = radius / n
    r = np.arange(n) * h
    rp = r + 0.5 * h
    rm = np.maximum(r - 0.5 * h, 0.0)
    ri = np.where(r > 0, r, 1.0)
    up = np.where(r > 0, kappa * rp / (ri * h**2), 4 * kappa / h**2)
    lo = kappa * rm[1:] / (ri[1:] * h**2)
    A = sparse.diags([lo, -(up + np.r_[0.0, lo]), up[:-1]], [-1, 0, 1], format="csc")
    b = np.zeros(n)
    b[-1] = up[-1] * T_wall
    sol = solve_ivp(
        lambda t, y: A @ y + b,
        (0, max(t_out)),
        np.full(n, T0),
        method="BDF",
        jac=A,
        t_eval=t_out,
        rtol=1e-10,
        atol=1e-10,
    )
    grid = np.r_[r, radius]
    return np.array([np.interp(r_out, grid, np.r_[y, T_wall]) for y in sol.y.T])


def test_cylinder_limits():
    r = np.linspace(0.0, 1.0, 7)
    assert np.allclose(cylinder_series(1.0, [0.0, 1e-3, 0.1, 1.0], **CYL), 100.0)
    assert np.allclose(cylinder_series(r, 10.0, **CYL), 100.0, atol=1e-12)
    at0 = cylinder_series(r, 0.0, **CYL)
    assert np.all(at0[:-1] == 0.0) and at0[-1] == 100.0
    # a tiny time needs many terms: interior still near T0
    assert abs(cylinder_series(0.0, 1e-5, **CYL)) < 1e-10
    assert cylinder_series(r[:, None], np.array([0.01, 0.05]), **CYL).shape == (7, 2)


def test_cylinder_against_radial_mol():
    r_out, t_out = np.array([0.0, 0.3, 0.7]), np.array([0.02, 0.05, 0.1])
    coarse = radial_mol(r_out, t_out, 200, **CYL)
    fine = radial_mol(r_out, t_out, 400, **CYL)
    mol = (4 * fine - coarse) / 3  # Richardson, second-order scheme
    series = cylinder_series(r_out[None, :], t_out[:, None], **CYL)
    assert np.allclose(series, mol, rtol=1e-4, atol=1e-3)
    # leading term only check at r = 0: T ~ 100 (1 - 2 e^{-kappa l1^2 t}/(l1 J1(l1)))
    assert 0.0 < series[1, 0] < 100.0


def test_heat_1d_constant_coefficients_exact():
    # T = exp(-t/4) cos(z/2): T_t = T_zz, T_z(0) = 0, Dirichlet at z = 2.
    exact = lambda z, t: np.exp(-t / 4) * np.cos(z / 2)
    times = [0.5, 1.0, 2.0]
    ref = heat_1d(
        0.0,
        2.0,
        rho_c_fn=lambda z: 1.0,
        k_fn=lambda z: 1.0,
        f_fn=lambda z, t: 0.0,
        T0_fn=lambda z: exact(z, 0.0),
        lower=("neumann", None),
        upper=("dirichlet", lambda t: exact(2.0, t)),
        times=times,
    )
    assert ref.error_estimate < 1e-6
    z = np.linspace(0.0, 2.0, 37)
    for t in times:
        assert np.max(np.abs(ref(z, t) - exact(z, t))) < 1e-6
    assert np.allclose(ref(z, 0), exact(z, 0.0))
    with pytest.raises(ValueError):
        ref(z, 0.7)


def test_heat_1d_variable_coefficients_manufactured():
    # T = e^{-t} cos(pi (1 - z)) + t, rho_c = 1 + z, k = 1 + z^2 on [0, 1];
    # Dirichlet at z = 0, zero flux at z = 1 (T_z(1) = 0); f = rho_c T_t - (k T_z)_z.
    def exact(z, t):
        return np.exp(-t) * np.cos(np.pi * (1 - z)) + t

    def f(z, t):
        c, s, e = np.cos(np.pi * (1 - z)), np.sin(np.pi * (1 - z)), np.exp(-t)
        return (1 + z) * (1 - e * c) - 2 * np.pi * z * e * s + np.pi**2 * (1 + z**2) * e * c

    times = np.array([0.25, 0.5, 1.0])
    ref = heat_1d(
        0.0,
        1.0,
        rho_c_fn=lambda z: 1 + z,
        k_fn=lambda z: 1 + z**2,
        f_fn=f,
        T0_fn=lambda z: exact(z, 0.0),
        lower=("dirichlet", lambda t: exact(0.0, t)),
        upper=("neumann", None),
        times=times,
    )
    assert ref.error_estimate < 1e-6
    z = np.linspace(0.0, 1.0, 41)
    for t in times:
        assert np.max(np.abs(ref(z, t) - exact(z, t))) < 1e-6


def test_heat_1d_fgm_case():
    times = np.round(np.arange(1, 11) * 0.1, 12)
    ref = heat_1d(
        0.0,
        1.0,
        rho_c_fn=lambda z: np.exp(3 * z),
        k_fn=lambda z: 5 * np.exp(3 * z),
        f_fn=lambda z, t: 0.0,
        T0_fn=lambda z: 0.0,
        lower=("neumann", None),
        upper=("dirichlet", lambda t: 10.0 * t),
        times=times,
    )
    assert ref.error_estimate < 1e-6
    z = np.linspace(0.0, 1.0, 51)
    T = ref(z, 1.0)
    assert T[-1] == pytest.approx(10.0, abs=1e-12)
    assert 0.0 < T[0] < 10.0
    assert np.all(np.diff(T) > 0)
    assert np.all(ref(z, 0) == 0.0)


def test_heat_1d_not_converged_raises(monkeypatch):
    import cpsph.problem.reference as reference

    monkeypatch.setattr(reference, "_MAX_NODES", 201)
    with pytest.raises(RuntimeError):
        heat_1d(
            0.0,
            1.0,
            rho_c_fn=lambda z: 1.0,
            k_fn=lambda z: 1.0,
            f_fn=lambda z, t: 0.0,
            T0_fn=lambda z: np.cos(np.pi * z),
            lower=("neumann", None),
            upper=("neumann", None),
            times=[0.1],
            tol=1e-14,
        )
