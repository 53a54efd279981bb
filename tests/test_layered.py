"""Tests for cpsph.problem.layered: exact steady and transient solutions of layered slabs."""

import math

import numpy as np
import pytest
from scipy import sparse
from scipy.integrate import solve_ivp

from cpsph.problem.layered import LayeredSlab, slab_stored_heat, slab_transient, wall_steady

# the wall: brick / insulation / plaster, 0 C outside (h = 20), 20 C inside (h = 5)
WALL = dict(k=[1.0, 0.04, 0.7], thickness=[0.10, 0.05, 0.15])

# two layers, contrast k 1:10 and rho_c 1:3, T = 1 at x = 0, h = 2 to a fluid at 0.5 at x = L
TWO = dict(
    k=[1.0, 10.0],
    rho_c=[1.0, 3.0],
    thickness=[0.4, 0.6],
    left=("dirichlet", 1.0),
    right=("convection", 2.0, 0.5),
    T0=0.0,
)

# nearly decoupled outer layers (effusivity ratio 1000 across a thin resistive core): the spectrum
# comes in near-degenerate pairs, much closer than pi / tau
PAIRS = dict(
    k=[1.0, 1e-3, 1.0],
    rho_c=[1.0, 1e-3, 1.0],
    thickness=[1.0, 0.01, 1.0],
    left=("dirichlet", 0.0),
    right=("dirichlet", 1.0),
    T0=2.0,
)


def gauss_layers(interfaces, n=200):
    """Gauss-Legendre nodes and weights, ``n`` per layer."""
    u, w = np.polynomial.legendre.leggauss(n)
    a, b = interfaces[:-1, None], interfaces[1:, None]
    return ((a + b) / 2 + (b - a) / 2 * u).ravel(), ((b - a) / 2 * w).ravel()


# -- wall_steady ------------------------------------------------------------------------------------


def test_wall_steady_three_layers():
    sol = wall_steady(**WALL, h_left=20.0, T_left=0.0, h_right=5.0, T_right=20.0)
    R = 1 / 20 + 0.10 / 1.0 + 0.05 / 0.04 + 0.15 / 0.7 + 1 / 5
    assert sol.R_total == pytest.approx(R, rel=1e-14)
    assert sol.q == pytest.approx((0.0 - 20.0) / R, rel=1e-14)  # about -11.02 W/m^2: heat flows to -x
    assert np.allclose(sol.interfaces, [0.0, 0.10, 0.15, 0.30], rtol=0, atol=1e-15)
    # q = -k dT/dx, the same in each layer (T sampled inside the layer)
    for k, a, b in zip(WALL["k"], sol.interfaces[:-1], sol.interfaces[1:]):
        x = np.linspace(a, b, 5)[1:-1]
        T = sol.T(x)
        assert -k * (T[-1] - T[0]) / (x[-1] - x[0]) == pytest.approx(sol.q, rel=1e-12)
    # ... and equal to what each fluid gives or takes at its face
    T_s = sol.T([0.0, 0.30])
    assert np.allclose(T_s, sol.T_interfaces[[0, -1]], rtol=0, atol=1e-14)
    assert 20.0 * (0.0 - T_s[0]) == pytest.approx(sol.q, rel=1e-12)
    assert 5.0 * (T_s[1] - 20.0) == pytest.approx(sol.q, rel=1e-12)


def test_wall_steady_dirichlet_and_insulated_faces():
    sol = wall_steady(**WALL, h_left=math.inf, T_left=10.0, h_right=5.0, T_right=20.0)
    assert sol.T_interfaces[0] == 10.0
    assert sol.q == pytest.approx(-10.0 / (0.1 + 1.25 + 0.15 / 0.7 + 0.2), rel=1e-14)
    sol = wall_steady(**WALL, h_left=0.0, T_left=99.0, h_right=5.0, T_right=20.0)
    assert sol.q == 0 and math.isinf(sol.R_total) and np.all(sol.T([0, 0.2, 0.3]) == 20.0)
    with pytest.raises(ValueError, match="insulated"):
        wall_steady(**WALL, h_left=0.0, T_left=0.0, h_right=0.0, T_right=0.0)
    with pytest.raises(ValueError, match="thickness"):
        wall_steady([1.0, 2.0], [0.1], h_left=1, T_left=0, h_right=1, T_right=0)
    with pytest.raises(ValueError, match="h_right"):
        wall_steady(**WALL, h_left=1, T_left=0, h_right=-1, T_right=0)


# -- slab_transient ---------------------------------------------------------------------------------


def test_homogeneous_slab_is_the_fourier_series():
    """Two equal layers, T(0) = T_a, T(L) = T_b, T(x, 0) = T0:
    T = T_a + (T_b - T_a) x/L + sum_n b_n sin(n pi x/L) exp(-kappa n^2 pi^2 t / L^2),
    b_n = 2/(n pi) [(T0 - T_a)(1 - (-1)^n) + (T_b - T_a)(-1)^n]."""
    k, C, L, Ta, Tb, T0 = 2.0, 4.0, 1.5, 3.0, -1.0, 7.0
    kappa = k / C
    x = np.linspace(0, L, 41)
    t = np.array([0.002, 0.05, 0.4])
    T = slab_transient(
        x, t, k=[k, k], rho_c=[C, C], thickness=[L / 2, L / 2], left=("dirichlet", Ta), right=("dirichlet", Tb), T0=T0
    )
    n = np.arange(1, 3001)[:, None, None]
    b = 2 / (n * np.pi) * ((T0 - Ta) * (1 - (-1.0) ** n) + (Tb - Ta) * (-1.0) ** n)
    exact = (
        Ta
        + (Tb - Ta) * x / L
        + np.sum(b * np.sin(n * np.pi * x / L) * np.exp(-kappa * (n * np.pi / L) ** 2 * t[:, None]), axis=0)
    )
    assert T.shape == (3, 41)
    assert np.max(np.abs(T - exact)) < 1e-10


def fv_two_layer(x_out, t_out, cells_per_m, *, k, rho_c, thickness, left, right, T0):
    """Independent finite-volume method of lines on cells whose faces include the interface.

    dT_j/dt = (F_{j-1/2} - F_{j+1/2}) / (rho_c_j dx), F = -G (T_{j+1} - T_j) with the face conductance
    G = 1 / (dx/(2 k_j) + dx/(2 k_{j+1})) (harmonic mean); Dirichlet face G = 2 k / dx, convective
    face G = 1 / (1/h + dx/(2 k)). Returns T at x_out by linear interpolation of the cell centres.
    """
    n = [round(cells_per_m * t) for t in thickness]
    dx = np.concatenate([np.full(m, t / m) for m, t in zip(n, thickness)])
    kc = np.concatenate([np.full(m, v) for m, v in zip(n, k)])
    Cc = np.concatenate([np.full(m, v) for m, v in zip(n, rho_c)])
    xc = np.cumsum(dx) - dx / 2
    G = 1 / (dx[:-1] / (2 * kc[:-1]) + dx[1:] / (2 * kc[1:]))
    G_left = 2 * kc[0] / dx[0]
    G_right = 1 / (1 / right[1] + dx[-1] / (2 * kc[-1]))
    m = Cc * dx
    diag = -np.r_[0.0, G] - np.r_[G, 0.0]
    diag[0] -= G_left
    diag[-1] -= G_right
    A = sparse.diags([G / m[1:], diag / m, G / m[:-1]], [-1, 0, 1], format="csc")
    src = np.zeros(xc.size)
    src[0] = G_left * left[1] / m[0]
    src[-1] += G_right * right[2] / m[-1]
    sol = solve_ivp(
        lambda _, y: A @ y + src,
        (0, t_out[-1]),
        np.full(xc.size, T0),
        method="BDF",
        jac=A,
        t_eval=t_out,
        rtol=1e-11,
        atol=1e-13,
    )
    assert sol.success
    return np.array([np.interp(x_out, xc, y) for y in sol.y.T])


def test_two_layer_against_finite_volumes():
    x = np.linspace(0.02, 0.98, 25)
    t = np.array([0.02, 0.1, 0.5, 2.0])
    T = slab_transient(x, t, **TWO)
    ref = fv_two_layer(x, t, 1000, **TWO)  # its error is O(dx^2): 3e-7 here, 5e-6 with 250 cells per m
    scale = 1.0  # the largest temperature difference in the problem
    assert np.max(np.abs(T - ref)) < 1e-5 * scale
    assert np.ptp(T, axis=1).min() > 0.05  # the profiles are not trivial


def test_interface_conditions():
    """T and k T_x continuous at x = 0.4 (one-sided differences, O(eps^2)), and the convective face."""
    slab = LayeredSlab(**TWO)
    xi, eps = 0.4, 1e-5
    for t in (0.01, 0.1, 1.0):
        T = slab.T(xi + eps * np.array([-3, -2, -1, 0, 1, 2, 3]), t)
        left = 3 * T[2] - 3 * T[1] + T[0]  # quadratic extrapolation from each side
        right = 3 * T[4] - 3 * T[5] + T[6]
        assert abs(left - T[3]) < 1e-11 and abs(right - T[3]) < 1e-11
        flux_left = -1.0 * (3 * T[3] - 4 * T[2] + T[1]) / (2 * eps)
        flux_right = -10.0 * (-3 * T[3] + 4 * T[4] - T[5]) / (2 * eps)
        assert abs(flux_left) > 0.1  # the gradient jumps tenfold, the flux does not
        assert flux_right == pytest.approx(flux_left, rel=1e-7)
        T = slab.T(1.0 - eps * np.arange(3), t)  # -k T_x = h (T - T_fluid) at x = L
        assert -10.0 * (3 * T[0] - 4 * T[1] + T[2]) / (2 * eps) == pytest.approx(2.0 * (T[0] - 0.5), rel=1e-7)


def test_large_time_tends_to_the_steady_wall():
    slab = LayeredSlab(**TWO)
    x = np.linspace(0, 1, 33)
    t_late = 40 / slab.eigenvalues(1)[0] ** 2  # exp(-40): below 1e-17
    steady = wall_steady(TWO["k"], TWO["thickness"], h_left=math.inf, T_left=1.0, h_right=2.0, T_right=0.5)
    assert np.max(np.abs(slab.T(x, t_late) - steady.T(x))) < 1e-12
    assert np.max(np.abs(slab.T(x, t_late / 4) - steady.T(x))) > 1e-6  # and it is still approaching at 10 / beta_0^2


@pytest.mark.parametrize("case", [TWO, PAIRS], ids=["two", "pairs"])
def test_initial_field_at_small_time(case):
    slab = LayeredSlab(**case)
    L = slab.length
    x = np.linspace(0.05 * L, 0.95 * L, 200)
    T = slab.T(x, 1e-5 * slab.tau**2)
    assert np.max(np.abs(T - case["T0"])) < 1e-3
    at0 = slab.T([0.0, 0.5 * L, L], 0.0)  # t = 0 is the initial field, face temperature on a Dirichlet face
    faces = [spec[1] if spec[0] == "dirichlet" else case["T0"] for spec in (case["left"], case["right"])]
    assert at0.tolist() == [faces[0], case["T0"], faces[1]]


# -- the eigenproblem -------------------------------------------------------------------------------


@pytest.mark.parametrize("case", [TWO, PAIRS], ids=["two", "pairs"])
def test_eigenvalues_roots_count_and_orthogonality(case):
    slab = LayeredSlab(**case)
    n = 60
    beta = slab.eigenvalues(n + 1)
    D = slab.boundary_determinant(beta)
    assert np.max(np.abs(D)) < 1e-9
    # every sign change of D on a grid fine for these spacings is one of the roots, and none is missed
    grid = np.linspace(1e-9, (beta[-2] + beta[-1]) / 2, 400_001)
    beta = beta[:-1]
    s = np.sign(slab.boundary_determinant(grid))
    changes = grid[np.flatnonzero(s[1:] != s[:-1])]
    assert changes.size == n
    assert np.all(np.abs(changes - beta) <= grid[1] - grid[0])
    # the asymptotic density, and the eigenfunctions' orthonormality with weight rho_c
    assert abs(n - beta[-1] * slab.tau / np.pi) <= (slab.k.size + 1) / 2
    xq, wq = gauss_layers(slab.interfaces)
    C = np.repeat(slab.rho_c, 200)
    X = slab.modes(xq, n)
    assert np.max(np.abs((X * C * wq) @ X.T - np.eye(n))) < 1e-10


def test_near_degenerate_pairs_are_all_found():
    slab = LayeredSlab(**PAIRS)
    beta = slab.eigenvalues(40)
    gaps = np.diff(beta)
    assert gaps.min() < 0.05 * np.pi / slab.tau  # closer than the scan step
    assert np.all(gaps > 0)


def test_stored_heat():
    slab = LayeredSlab(**TWO)
    xq, wq = gauss_layers(slab.interfaces, 200)
    C = np.repeat(slab.rho_c, 200)
    t = np.array([0.0, 0.003, 0.1, 1.0])
    E = slab.stored_heat(t)
    quad = slab.T(xq, t) @ (C * wq)
    assert E[0] == 0.0
    assert np.max(np.abs(E[1:] - quad[1:])) < 1e-9
    assert slab_stored_heat(0.1, **TWO) == pytest.approx(E[2], rel=1e-14)


def test_insulated_faces():
    # one face insulated: the steady state is uniform at the other fluid's temperature
    slab = LayeredSlab(**{**TWO, "left": ("neumann",)})
    assert np.all(slab.T_steady([0, 0.5, 1]) == 0.5)
    beta0 = slab.eigenvalues(1)[0]
    assert np.max(np.abs(slab.T(np.linspace(0, 1, 9), 40 / beta0**2) - 0.5)) < 1e-12
    assert slab.stored_heat(40 / beta0**2) == pytest.approx(0.5 * (0.4 + 1.8), rel=1e-12)
    # both insulated: nothing happens
    T = slab_transient([0, 0.3, 1], [0, 1, 10], **{**TWO, "left": ("neumann",), "right": ("convection", 0.0, 9.0)})
    assert np.all(T == TWO["T0"])


def test_shapes_and_bad_arguments():
    assert slab_transient(0.5, 0.1, **TWO).shape == (1,)
    assert slab_transient([0.1, 0.5], [0.1], **TWO).shape == (1, 2)
    assert slab_transient([0.1, 0.5, 0.7], [0.1, 0.2], **TWO).shape == (2, 3)
    with pytest.raises(ValueError, match="x"):
        slab_transient([1.5], 0.1, **TWO)
    with pytest.raises(ValueError, match="t"):
        slab_transient([0.5], -1.0, **TWO)
    with pytest.raises(ValueError, match="right"):
        slab_transient([0.5], 0.1, **{**TWO, "right": ("robin", 1.0)})
    with pytest.raises(ValueError, match="rho_c"):
        slab_transient([0.5], 0.1, **{**TWO, "rho_c": [1.0, -3.0]})
    with pytest.warns(RuntimeWarning, match="max_terms"):
        slab_transient([0.5], 1e-9, **TWO, max_terms=50)
