"""Reference solutions used to judge the SPH heat-conduction results.

Two references are provided:

* :func:`cylinder_series` -- the Fourier-Bessel series for an infinite
  cylinder whose wall is held at a fixed temperature;
* :func:`heat_1d` -- a refined method-of-lines solution of the 1-D
  variable-coefficient heat equation
  ``rho_c(z) T_t = (k(z) T_z)_z + f(z, t)``.
"""

from functools import lru_cache

import numpy as np
from scipy import sparse
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline
from scipy.special import j0, j1, jn_zeros

from ..errors import CaseError
from .case import Case

__all__ = ["cylinder_series", "heat_1d"]

_MAX_TERMS = 20000
_MAX_NODES = 20001


@lru_cache(maxsize=1)
def _bessel_terms():
    """Zeros ``l_n`` of J0 and the coefficients ``2 / (l_n J1(l_n))``."""
    lam = jn_zeros(0, _MAX_TERMS)
    return lam, 2.0 / (lam * j1(lam))


def cylinder_series(r, t, *, radius, kappa, T_wall, T0=0.0, tol=1e-14):
    r"""Temperature in an infinite cylinder with a fixed wall temperature.

    Solves ``T_t = kappa Lap T`` on ``r <= R`` with ``T(R, t) = T_wall`` and
    ``T(r, 0) = T0`` (constant).  The separated solution is

    .. math::

        T(r, t) = T_w + (T_0 - T_w)\, 2 \sum_{n \ge 1}
            \frac{\exp(-\kappa \lambda_n^2 t / R^2)\, J_0(\lambda_n r / R)}
                 {\lambda_n J_1(\lambda_n)},

    with :math:`\lambda_n` the positive zeros of :math:`J_0`.

    Parameters
    ----------
    r, t : array_like
        Radii (``0 <= r <= radius``) and times (``t >= 0``); broadcast
        against each other.
    radius, kappa : float
        Cylinder radius ``R`` and diffusivity ``kappa = k / (rho c)``.
    T_wall, T0 : float
        Wall temperature and uniform initial temperature.
    tol : float
        The series is cut at the first ``N`` with
        ``exp(-kappa l_N^2 t_min / R^2) < tol`` (using
        ``l_n ~ (n - 1/4) pi``), capped at 20000 terms, where ``t_min`` is the
        smallest positive time requested.

    Returns
    -------
    numpy.ndarray
        ``T`` with the broadcast shape of ``r`` and ``t``.  At ``t == 0`` it
        is ``T0`` for ``r < radius`` and ``T_wall`` at ``r == radius``.
    """
    r, t = np.broadcast_arrays(np.asarray(r, float), np.asarray(t, float))
    out = np.where(r >= radius, float(T_wall), float(T0))
    live = (t > 0) & (r < radius)
    if not live.any():
        return out
    rs, ts = r[live] / radius, t[live] * kappa / radius**2
    lam_needed = np.sqrt(-np.log(tol) / ts.min())
    n_terms = min(int(np.ceil(lam_needed / np.pi + 0.25)) + 2, _MAX_TERMS)
    lam, coef = _bessel_terms()
    total = np.zeros(rs.shape)
    for s in range(0, n_terms, 256):  # blocks keep memory bounded
        lb, cb = lam[s : min(s + 256, n_terms)], coef[s : min(s + 256, n_terms)]
        total += np.sum(cb * np.exp(-np.outer(ts, lb**2)) * j0(np.outer(rs, lb)), axis=1)
    out[live] = T_wall + (T0 - T_wall) * total
    return out


def _as_field(value, z):
    """Broadcast a coefficient function's result to ``z``'s shape."""
    return np.array(np.broadcast_to(np.asarray(value, float), z.shape))


class Heat1DReference:
    """Callable 1-D reference solution ``ref(z, t)``.

    Attributes
    ----------
    times : numpy.ndarray
        Output times at which the solution is stored.
    nodes : int
        Number of grid nodes ``M`` of the (finest) grid used.
    error_estimate : float
        Richardson estimate of the absolute error, ``max |T_M - T_{M'}| / 3``
        over the common nodes and all output times (``M'`` the previous,
        coarser grid); below ``tol``.
    abs_error_estimate : float
        The same number (kept as an explicit name).
    grid : numpy.ndarray
        The ``M`` node positions.
    values : numpy.ndarray
        Nodal temperatures, shape ``(len(times), M)``.
    """

    def __init__(self, grid, times, values, T0_fn, abs_error_estimate):
        self.grid, self.times, self.values = grid, times, values
        self.nodes, self.abs_error_estimate = grid.size, abs_error_estimate
        self.error_estimate = abs_error_estimate
        self._T0_fn = T0_fn
        self._splines = [CubicSpline(grid, v) for v in values]

    def __call__(self, z, t):
        """Temperature at positions ``z`` and time ``t`` (0 or an output time).

        Values between nodes come from a cubic spline through the nodal
        solution.
        """
        z = np.asarray(z, float)
        if t == 0:
            return _as_field(self._T0_fn(z), z)
        hit = np.flatnonzero(np.isclose(self.times, t, rtol=1e-12, atol=1e-14))
        if hit.size == 0:
            raise ValueError(f"t={t!r} is not one of the output times {self.times}")
        return self._splines[hit[0]](z)


def _solve_grid(M, z0, z1, rho_c_fn, k_fn, f_fn, T0_fn, bcs, times):
    """Method-of-lines solve on ``M`` uniform nodes; returns ``(z, T)``.

    Conservative scheme, ``k`` at half nodes, with the fluxes
    ``F_{i+1/2} = k_{i+1/2} (T_{i+1} - T_i) / h^2``:

    ``rho_c_i dT_i/dt = F_{i+1/2} - F_{i-1/2} + f_i``;

    a zero-flux end uses the mirror ghost ``T_{-1} = T_1``, i.e. the
    half-cell ``rho_c_0 dT_0/dt = 2 F_{1/2} + f_0``; a Dirichlet end node is
    set to ``g(t)`` and removed from the unknowns.  The right-hand side is
    evaluated in this flux form (differences first), which keeps its
    round-off proportional to ``|T_z|`` rather than ``|T| / h^2`` so the
    stiff BDF Newton iterations still converge on fine grids.
    """
    z = np.linspace(z0, z1, M)
    h = z[1] - z[0]
    kh = _as_field(k_fn(0.5 * (z[1:] + z[:-1])), z[1:]) / h**2  # k_{i+1/2}/h^2
    rc = _as_field(rho_c_fn(z), z)
    wl = np.r_[0.0, np.ones(M - 2), 2.0]  # weight of F_{i-1/2} (2: mirror)
    wr = np.r_[2.0, np.ones(M - 2), 0.0]  # weight of F_{i+1/2}
    L = sparse.diags(
        [wl[1:] * kh, -(wl * np.r_[0.0, kh] + wr * np.r_[kh, 0.0]), wr[:-1] * kh], [-1, 0, 1], format="csr"
    )
    L = sparse.diags(1.0 / rc) @ L  # exact Jacobian of the full system
    dirichlet = [(i, bc[1]) for i, bc in zip((0, M - 1), bcs) if bc[0] == "dirichlet"]
    unk = np.setdiff1d(np.arange(M), [i for i, _ in dirichlet])
    A = L[unk][:, unk].tocsc()
    zu = z[unk]
    T_full = _as_field(T0_fn(z), z)

    def rhs(t, y):
        T_full[unk] = y
        for i, g in dirichlet:
            T_full[i] = float(g(t))
        F = kh * np.diff(T_full)
        div = wr * np.r_[F, 0.0] - wl * np.r_[0.0, F]
        return (div[unk] + _as_field(f_fn(zu, t), zu)) / rc[unk]

    y0 = T_full[unk].copy()
    g_max = max((abs(float(g(t))) for _, g in dirichlet for t in times), default=0.0)
    scale = max(1.0, np.abs(y0).max(initial=0.0), g_max)
    sol = solve_ivp(rhs, (0.0, times[-1]), y0, method="BDF", t_eval=times, jac=A, rtol=1e-10, atol=1e-12 * scale)
    if not sol.success:
        raise RuntimeError(f"solve_ivp failed on {M} nodes: {sol.message}")
    T = np.empty((times.size, M))
    T[:, unk] = sol.y.T
    for i, g in dirichlet:
        T[:, i] = [float(g(t)) for t in times]
    return z, T


def heat_1d(z0, z1, *, rho_c_fn, k_fn, f_fn, T0_fn, lower, upper, times, tol=1e-6):
    r"""Grid-refined method-of-lines reference for the 1-D heat equation.

    Solves

    .. math:: \rho c(z)\, T_t = (k(z)\, T_z)_z + f(z, t), \qquad z_0 \le z \le z_1,

    with ``T(z, 0) = T0_fn(z)``, by a conservative second-order finite-volume
    discretisation on ``M`` uniform nodes (``k`` at half nodes, mirror ghost
    at zero-flux ends, Dirichlet end values eliminated) integrated with
    ``solve_ivp`` (BDF, exact sparse Jacobian, ``rtol = 1e-10``).  Starting
    from ``M = 101`` the intervals are doubled (``M -> 2M - 1``) until the
    Richardson estimate of the finer grid's error,
    ``max |T_fine - T_coarse| / 3`` over the common nodes and all output
    times, is below ``tol``: the reference is refined until its own
    estimated (absolute) error is below ``tol`` (default 1e-6) at every output
    time. For the paper's fgm case that takes M = 801 nodes, in about a second.  The finest nodal solution is returned, interpolated in ``z`` by a
    cubic spline.

    Parameters
    ----------
    z0, z1 : float
        Interval ends.
    rho_c_fn, k_fn : callable
        ``rho_c_fn(z)``, ``k_fn(z)``: volumetric heat capacity and
        conductivity on an array ``z`` (a scalar return is broadcast).
    f_fn : callable
        Source ``f_fn(z, t)``.
    T0_fn : callable
        Initial temperature ``T0_fn(z)``.
    lower, upper : tuple
        Boundary condition at ``z0`` / ``z1``: ``("dirichlet", g)`` with
        ``g(t)`` a float, or ``("neumann", None)`` for zero flux
        ``k T_z = 0``.
    times : sequence of float
        Output times (> 0, increasing).
    tol : float
        Target for the estimated absolute error.

    Returns
    -------
    Heat1DReference
        ``ref(z, t)`` for ``t`` in ``times`` or ``t == 0``; attributes
        ``nodes`` (``M``), ``error_estimate`` (absolute, ``< tol``) and
        ``abs_error_estimate``.

    Raises
    ------
    RuntimeError
        If the estimate is still above the target on the last grid whose
        size stays within 20001 nodes (``M = 12801``).
    """
    times = np.asarray(times, float)
    bcs = (lower, upper)
    for bc in bcs:
        if bc[0] not in ("dirichlet", "neumann"):
            raise ValueError(f"unknown boundary condition {bc[0]!r}")
    args = (z0, z1, rho_c_fn, k_fn, f_fn, T0_fn, bcs, times)
    M = 101
    _, coarse = _solve_grid(M, *args)
    while 2 * M - 1 <= _MAX_NODES:
        M = 2 * M - 1
        z, fine = _solve_grid(M, *args)
        est = np.abs(fine[:, ::2] - coarse).max() / 3.0
        if est < tol:
            return Heat1DReference(z, times, fine, T0_fn, est)
        coarse = fine
    raise RuntimeError(f"heat_1d not converged at M={M}: estimate {est:.3g}")


# ------------------------------------------------------------------ the reference of a case


def reference_fn(case: Case, x: np.ndarray):
    """A function ``t -> T_exact`` on the particles, or None when the case has no exact or reference solution."""
    if case.exact is None:
        return None
    cols = (x[:, 0], x[:, 1], x[:, 2])
    if case.exact == "cylinder-series":
        return _cylinder_reference(case, x)
    if case.exact == "fgm-1d":
        return _heat_1d_reference(case, x)
    if case.exact == "layered-1d":
        return _layered_reference(case, x)
    return lambda t: case.exact.fn(*cols, t)


def _constant(expr, where, what):
    if not expr.is_constant:
        raise CaseError(where, f"the reference {what} needs a constant here, got {expr}")
    return float(expr.sym)


def _cylinder_reference(case: Case, x):
    """The infinite-cylinder series: constant k/(rho c), constant wall value and initial value, insulated caps."""
    d = case.domain
    kappa = _constant(case.k, "material.k", "cylinder-series") / (
        _constant(case.rho, "material.rho", "cylinder-series") * _constant(case.c, "material.c", "cylinder-series")
    )
    side = case.face_condition("side")
    if side is None or side.type != "dirichlet":
        raise CaseError("boundary.side", "the reference cylinder-series needs a dirichlet side")
    T_wall = _constant(side.T, "boundary.side.T", "cylinder-series")
    T0 = _constant(case.T0, "initial.T", "cylinder-series")
    for cap in ("bottom", "top"):
        if getattr(case.face_condition(cap), "type", None) != "neumann":
            raise CaseError(
                f"boundary.{cap}", "the reference cylinder-series needs zero-flux caps (an infinite cylinder)"
            )
    if not _constant(case.f, "source.f", "cylinder-series") == 0.0:
        raise CaseError("source.f", "the reference cylinder-series needs f = 0")
    r = np.hypot(x[:, 0] - d.centre[0], x[:, 1] - d.centre[1])
    return lambda t: cylinder_series(r, t, radius=d.radius, kappa=kappa, T_wall=T_wall, T0=T0)


def _heat_1d_reference(case: Case, x):
    """The 1-D method-of-lines reference along z, for a case that is 1-D in truth (the paper's fgm)."""
    lower, upper = case.domain.lower, case.domain.upper
    for name in ("rho", "c", "k", "T0", "f"):
        expr = getattr(case, name)
        if expr.variables & {"x", "y"}:
            raise CaseError(
                f"{'initial.T' if name == 'T0' else 'source.f' if name == 'f' else 'material.' + name}",
                "the reference fgm-1d needs a function of z (and t) only",
            )
    for face in ("xmin", "xmax", "ymin", "ymax"):
        if getattr(case.face_condition(face), "type", None) != "neumann":
            raise CaseError(f"boundary.{face}", "the reference fgm-1d needs zero-flux x and y faces")

    def end(face):
        bc = case.face_condition(face)
        if bc is None or bc.type not in ("dirichlet", "neumann"):
            raise CaseError("boundary", f"the reference fgm-1d needs one dirichlet or zero-flux condition on {face}")
        if bc.type == "neumann":
            return ("neumann", None)
        if bc.T.variables - {"t"}:
            raise CaseError(f"boundary.{face}.T", "the reference fgm-1d needs a value depending on t only")
        return ("dirichlet", lambda t: float(bc.T.fn(0.0, 0.0, 0.0, t)))

    ref = heat_1d(
        lower[2],
        upper[2],
        rho_c_fn=lambda z: case.rho.fn(0.0, 0.0, z) * case.c.fn(0.0, 0.0, z),
        k_fn=lambda z: case.k.fn(0.0, 0.0, z),
        f_fn=lambda z, t: case.f.fn(0.0, 0.0, z, t),
        T0_fn=lambda z: case.T0.fn(0.0, 0.0, z),
        lower=end("zmin"),
        upper=end("zmax"),
        times=list(case.outputs),
    )
    z = x[:, 2]
    return lambda t: ref(z, t)


def _layered_reference(case: Case, x):
    """The exact layered slab (:mod:`cpsph.problem.layered`) for a box whose materials are layers across
    one axis: constant rho, c, k per layer, constant dirichlet, convection or zero-flux conditions on that
    axis's two faces, zero flux on the four others, a uniform initial value and no source. A steady run
    (run.steady) takes its steady profile."""
    from . import materials
    from .layered import LayeredSlab

    d = case.domain
    what = "layered-1d"
    conditions = {face: case.face_condition(face) for face in d.faces}
    for face, bc in conditions.items():
        if bc is None:
            raise CaseError("boundary", f"the reference {what} needs one condition on the whole of face {face}")
    ends = [a for a in range(3) if any(conditions[f"{'xyz'[a]}{s}"].type != "neumann" for s in ("min", "max"))]
    if len(ends) != 1:
        raise CaseError("boundary", f"the reference {what} needs zero flux on the faces of two axes (a 1-D slab)")
    axis = ends[0]
    T0 = _constant(case.T0, "initial.T", what)
    if _constant(case.f, "source.f", what) != 0.0:
        raise CaseError("source.f", f"the reference {what} needs f = 0")
    lo, hi = d.lower[axis], d.upper[axis]
    planes = {lo, hi}
    for m in case.materials:
        if m.box is None:
            raise CaseError(f"material.{m.name}", f"the reference {what} needs box regions (layers)")
        planes |= {v for v in (m.box[0][axis], m.box[1][axis]) if lo < v < hi}
    planes = sorted(planes)
    mids = 0.5 * (np.array(planes[:-1]) + np.array(planes[1:]))
    others = [a for a in range(3) if a != axis]
    layer_ids = None
    for corner in ((0, 0), (0, 1), (1, 0), (1, 1), (0.5, 0.5)):
        pts = np.zeros((len(mids), 3))
        pts[:, axis] = mids
        for a, c in zip(others, corner):
            pts[:, a] = d.lower[a] + c * (d.upper[a] - d.lower[a])
        ids = materials.assign(case, pts)
        if layer_ids is not None and not np.array_equal(ids, layer_ids):
            raise CaseError("material", f"the reference {what} needs layers across {'xyz'[axis]} (1-D materials)")
        layer_ids = ids
    mats = materials.all_materials(case)
    coef = {
        name: [_constant(getattr(mats[i], name), f"material.{mats[i].name}.{name}", what) for i in layer_ids]
        for name in ("rho", "c", "k")
    }

    def end(face):
        bc = conditions[face]
        if bc.type == "neumann":
            return ("neumann",)
        if bc.type == "dirichlet":
            return ("dirichlet", _constant(bc.T, f"boundary.{bc.name}.T", what))
        if bc.type == "convection" and bc.q is None:
            h = _constant(bc.h, f"boundary.{bc.name}.h", what)
            return ("convection", h, _constant(bc.T_inf, f"boundary.{bc.name}.T_inf", what))
        raise CaseError(f"boundary.{bc.name}", f"the reference {what} takes dirichlet, convection or neumann ends")

    name = "xyz"[axis]
    slab = LayeredSlab(
        k=coef["k"],
        rho_c=[r * c for r, c in zip(coef["rho"], coef["c"])],
        thickness=list(np.diff(planes)),
        left=end(f"{name}min"),
        right=end(f"{name}max"),
        T0=T0,
    )
    s = x[:, axis] - lo
    if case.steady:
        steady = slab.T_steady(s)
        return lambda t: steady
    return lambda t: slab.T(s, t)
