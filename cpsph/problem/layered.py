r"""Exact 1-D solutions for layered (multi-material) slabs.

These are the references for cpsph's sharp material interfaces. Layers of constant ``k`` and
``rho_c`` lie in series (layer 0 starts at ``x = 0``) and touch perfectly: ``T`` and the flux
``k T_x`` are continuous across every interface.

* :func:`wall_steady` -- steady conduction through a composite wall with convective (or fixed
  temperature) faces: thermal resistances in series.
* :class:`LayeredSlab`, :func:`slab_transient`, :func:`slab_stored_heat` -- the transient from a
  uniform initial temperature: the steady profile plus the eigenfunction series of the
  homogeneous problem. Eigenvalues come from a 2x2 transfer matrix per layer.

A face is written ``("dirichlet", T)``, ``("convection", h, T_fluid)`` or ``("neumann",)``
(insulated, the same as ``h = 0``). In :func:`wall_steady` a face is the coefficient ``h`` and the
fluid temperature, and ``h = math.inf`` means a fixed surface temperature.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

__all__ = ["LayeredSlab", "WallSolution", "slab_stored_heat", "slab_transient", "wall_steady"]

_CHUNK = 1 << 22  # mode values evaluated at once (terms x points), to keep memory bounded


def _layers(name, values, n=None):
    """``values`` as a 1-D float array of positive finite numbers (length ``n`` if given)."""
    a = np.atleast_1d(np.asarray(values, dtype=float))
    if a.ndim != 1 or a.size == 0:
        raise ValueError(f"{name}: expected a non-empty 1-D sequence, got shape {a.shape}")
    if n is not None and a.size != n:
        raise ValueError(f"{name}: expected {n} values (one per layer), got {a.size}")
    if not np.all(np.isfinite(a) & (a > 0)):
        raise ValueError(f"{name}: every value must be finite and > 0, got {a.tolist()}")
    return a


def _coefficient(name, h):
    """A heat-transfer coefficient: ``0 <= h <= inf`` (``inf`` is a fixed surface temperature)."""
    h = float(h)
    if not h >= 0:  # also rejects nan
        raise ValueError(f"{name}: expected 0 <= h <= inf, got {h!r}")
    return h


def _face(spec, side):
    """``(h, T_fluid)`` of a face spec; ``h = inf`` is Dirichlet, ``h = 0`` insulated."""
    if isinstance(spec, str):
        spec = (spec,)
    try:
        kind, args = str(spec[0]).lower(), tuple(spec[1:])
    except (TypeError, IndexError):
        raise ValueError(f"{side}: expected a tuple such as ('dirichlet', T), got {spec!r}") from None
    if kind == "dirichlet" and len(args) == 1:
        return math.inf, float(args[0])
    if kind == "convection" and len(args) == 2:
        return _coefficient(f"{side} h", args[0]), float(args[1])
    if kind in ("neumann", "insulated") and (not args or (len(args) == 1 and float(args[0]) == 0.0)):
        return 0.0, 0.0
    raise ValueError(
        f"{side}: expected ('dirichlet', T), ('convection', h, T_fluid) or ('neumann',) (zero flux only), got {spec!r}"
    )


@dataclass(frozen=True, eq=False)
class WallSolution:
    """Steady temperature of a composite wall (see :func:`wall_steady`).

    Attributes
    ----------
    q : float
        Heat flux in ``+x`` (W/m^2), the same in every layer.
    R_total : float
        Total resistance ``1/h_left + sum(t_i/k_i) + 1/h_right`` (m^2 K/W); ``inf`` with an insulated face.
    interfaces : numpy.ndarray
        The planes ``0 = x_0 < x_1 < ... < x_N = L``.
    T_interfaces : numpy.ndarray
        Temperature on each plane; the first and last are the two surface temperatures.
    """

    q: float
    R_total: float
    interfaces: np.ndarray
    T_interfaces: np.ndarray

    def T(self, x):
        """Temperature at ``x`` (array_like, ``0 <= x <= L``): linear within each layer."""
        x = np.asarray(x, dtype=float)
        L = self.interfaces[-1]
        if np.any(~((x >= -1e-12 * L) & (x <= L * (1 + 1e-12)))):
            raise ValueError(f"x: every position must lie in [0, {L}]")
        return np.interp(x, self.interfaces, self.T_interfaces)


def wall_steady(k, thickness, *, h_left, T_left, h_right, T_right):
    r"""Steady conduction through layers in series between two fluids.

    With no sources the flux ``q = -k T_x`` is the same in every layer, so ``T`` is linear in each
    and the resistances add:

    .. math::

        q = \frac{T_{left} - T_{right}}{R}, \qquad
        R = \frac{1}{h_{left}} + \sum_i \frac{t_i}{k_i} + \frac{1}{h_{right}},

    ``T(0) = T_left - q / h_left`` and ``T`` drops by ``q t_i / k_i`` across layer ``i``.

    Parameters
    ----------
    k, thickness : array_like
        Conductivity (W/(m K)) and thickness (m) of each layer, layer 0 at ``x = 0``.
    h_left, T_left : float
        Coefficient (W/(m^2 K)) and temperature of the fluid at ``x = 0``; ``h_left = math.inf``
        holds the surface at ``T_left``.
    h_right, T_right : float
        The same at ``x = L``.

    Returns
    -------
    WallSolution
        With one face insulated (``h = 0``) the wall is uniform at the other fluid's temperature
        and ``q = 0``; both insulated leaves ``T`` undetermined and raises ``ValueError``.
    """
    k = _layers("k", k)
    t = _layers("thickness", thickness, k.size)
    h_left, h_right = _coefficient("h_left", h_left), _coefficient("h_right", h_right)
    T_left, T_right = float(T_left), float(T_right)
    if h_left == 0 and h_right == 0:
        raise ValueError("h_left, h_right: both faces insulated, the steady temperature is not determined")
    x = np.concatenate([[0.0], np.cumsum(t)])
    r_face = [math.inf if h == 0 else 1.0 / h for h in (h_left, h_right)]
    r_layer = np.concatenate([[0.0], np.cumsum(t / k)])
    R_total = r_face[0] + r_layer[-1] + r_face[1]
    if math.isinf(R_total):  # one face insulated: no flow, uniform at the other fluid
        q, T_int = 0.0, np.full(x.size, T_right if h_left == 0 else T_left)
    else:
        q = (T_left - T_right) / R_total
        T_int = (T_left - q * r_face[0]) - q * r_layer
    x.setflags(write=False)
    T_int.setflags(write=False)
    return WallSolution(q=float(q), R_total=float(R_total), interfaces=x, T_interfaces=T_int)


def _s3(y):
    """``(y - sin y) / y^3`` (-> 1/6), without cancellation at small ``y``."""
    y = np.asarray(y, dtype=float)
    small = np.abs(y) < 0.5
    yb = np.where(small, 1.0, y)
    direct = (yb - np.sin(yb)) / yb**3
    z = np.where(small, y, 0.0) ** 2
    series = 1 / 6 - z / 120 + z**2 / 5040 - z**3 / 362880 + z**4 / 39916800 - z**5 / 6227020800
    return np.where(small, series, direct)


def _f3(y):
    """``(sin y - y cos y) / y^3`` (-> 1/3), without cancellation at small ``y``."""
    y = np.asarray(y, dtype=float)
    small = np.abs(y) < 0.5
    yb = np.where(small, 1.0, y)
    direct = (np.sin(yb) - yb * np.cos(yb)) / yb**3
    z = np.where(small, y, 0.0) ** 2
    series = 1 / 3 - z / 30 + z**2 / 840 - z**3 / 45360 + z**4 / 3991680 - z**5 / 518918400
    return np.where(small, series, direct)


def _sinc(y):
    """``sin y / y``."""
    return np.sinc(np.asarray(y) / np.pi)


class LayeredSlab:
    r"""Exact transient of a multi-layer slab from a uniform temperature.

    In layer ``i`` (``x_i < x < x_i + t_i``) ``rho_c_i T_t = k_i T_xx``; ``T`` and ``k T_x`` are
    continuous at the interfaces; ``T(x, 0) = T0``; each face is Dirichlet, convective or insulated
    (see the module docstring). The solution is

    .. math::

        T = T_s(x) + \sum_{n \ge 0} c_n X_n(x)\, e^{-\beta_n^2 t}, \qquad
        X_n = A_{ni} \cos w_{ni}(x - x_i) + B_{ni} \sin w_{ni}(x - x_i), \quad
        w_{ni} = \beta_n \sqrt{\rho c_i / k_i},

    with ``T_s`` the steady profile (:func:`wall_steady`; uniform at the fluid temperature when one
    face is insulated, and ``T0`` with no series at all when both are), and ``X_n`` the
    eigenfunctions of the homogeneous problem, orthonormal with weight ``rho_c``:
    ``int rho_c X_m X_n dx = delta_mn``, so ``c_n = int rho_c (T0 - T_s) X_n dx``, integrated
    analytically layer by layer (``T_s`` is linear in each).

    **Eigenvalues.** The state ``(X, k X')`` crosses layer ``i`` by the transfer matrix
    ``[[cos, sin / z_i], [-z_i sin, cos]]`` of ``beta tau_i``, with ``z_i = beta e_i``,
    ``e_i = sqrt(k_i rho_c_i)`` and ``tau_i = t_i sqrt(rho_c_i / k_i)``; ``beta_n`` are the zeros of
    the right-face condition applied to the product, :meth:`boundary_determinant`. Scaled as
    ``(X, k X' / z_i) = R (cos phi, sin phi)`` the matrix is a rotation ``phi -> phi - beta tau_i``
    and an interface maps ``tan phi -> (e_i / e_{i+1}) tan phi``, a fixed increasing map of each
    quadrant onto itself. So the determinant is ``D = -R sin g`` with the phase (Pruefer angle)

    .. math::

        g(\beta) = \gamma(\beta) - \phi_{end}(\beta),

    strictly increasing (``gamma = -atan(h_right / z_N)``, ``phi`` starts at ``atan(h_left / z_0)``),
    and ``beta_n`` is the single root of ``g = n pi`` (``n = 0, 1, ...``; ``g(0+) = -pi``, or
    ``-pi/2`` with one face insulated). The phase is scanned with step ``pi / (20 tau)``,
    ``tau = sum tau_i``, each ``n pi`` is bracketed by the scan cell it falls in (widened by a cell
    each way) and refined by ``scipy.optimize.brentq`` on ``g - n pi``. Roots closer together than the step (nearly decoupled layers give
    near-degenerate pairs) fall into the same cell and are still separated, since each has its own
    target ``n pi``: none is missed, whatever its spacing. The count is checked against the
    asymptotic density: as each interface moves ``phi`` by less than ``pi/2``,
    ``n - (N - 1)/2 < beta_n tau / pi < n + 1 + (N - 1)/2`` for ``N`` layers.

    Parameters
    ----------
    k, rho_c, thickness : array_like
        Per layer: conductivity (W/(m K)), volumetric heat capacity (J/(m^3 K)), thickness (m).
    left, right : tuple
        The faces at ``x = 0`` and ``x = L``.
    T0 : float
        The uniform initial temperature.
    """

    def __init__(self, *, k, rho_c, thickness, left, right, T0=0.0):
        self.k = _layers("k", k)
        self.rho_c = _layers("rho_c", rho_c, self.k.size)
        self.thickness = _layers("thickness", thickness, self.k.size)
        self.T0 = float(T0)
        self.h_left, self.T_left = _face(left, "left")
        self.h_right, self.T_right = _face(right, "right")
        self.interfaces = np.concatenate([[0.0], np.cumsum(self.thickness)])
        self.length = float(self.interfaces[-1])
        self._slow = np.sqrt(self.rho_c / self.k)  # w_i / beta
        self._tau = self.thickness * self._slow
        self._e = np.sqrt(self.k * self.rho_c)
        self._ratio = self._e[:-1] / self._e[1:]
        self.tau = float(self._tau.sum())
        #: both faces insulated: T stays T0, no series
        self.insulated = self.h_left == 0 and self.h_right == 0
        self.steady = (
            None
            if self.insulated
            else wall_steady(
                self.k,
                self.thickness,
                h_left=self.h_left,
                T_left=self.T_left,
                h_right=self.h_right,
                T_right=self.T_right,
            )
        )
        n = self.k.size
        self._beta = np.empty(0)
        self._A, self._B = np.empty((0, n)), np.empty((0, n))
        self._c, self._heat = np.empty(0), np.empty(0)

    # -- eigenvalues ------------------------------------------------------------------------------

    def _phase(self, beta):
        """Phase ``g(beta)`` and, per layer, the scaled state ``R_i (cos phi_i, sin phi_i)`` at its left end."""
        beta = np.asarray(beta, dtype=float)
        phi = np.arctan2(self.h_left, beta * self._e[0]) + 0.0 * beta
        R = np.ones_like(phi)
        phis, Rs = [], []
        for i, tau in enumerate(self._tau):
            phis.append(phi)
            Rs.append(R)
            phi = phi - beta * tau
            if i < self._ratio.size:
                c, s = np.cos(phi), self._ratio[i] * np.sin(phi)
                R = R * np.hypot(c, s)
                phi = phi + (np.arctan2(s, c) - phi + np.pi) % (2 * np.pi) - np.pi
        g = -np.arctan2(self.h_right, beta * self._e[-1]) - phi
        return g, np.stack(phis, axis=-1), np.stack(Rs, axis=-1)

    def _g(self, beta):
        """Scalar ``g(beta)`` for the root finder (math, not numpy: many calls)."""
        phi = math.atan2(self.h_left, beta * self._e[0])
        for i, tau in enumerate(self._tau):
            phi -= beta * tau
            if i < self._ratio.size:
                target = math.atan2(self._ratio[i] * math.sin(phi), math.cos(phi))
                phi += (target - phi + math.pi) % (2 * math.pi) - math.pi
        return -math.atan2(self.h_right, beta * self._e[-1]) - phi

    def boundary_determinant(self, beta):
        """The right-face condition on the transfer-matrix product, scaled to ``O(1)``.

        ``(X, k X')`` starts from the left condition, normalised as ``(X, k X' / z_0)`` of unit
        length, and crosses the layers by their transfer matrices; ``D = X(L)`` for a Dirichlet
        right face, else ``D = (k X'(L) + h X(L)) / sqrt(z_N^2 + h^2)``. Zero at the eigenvalues,
        equal to ``-R sin g(beta)`` (class docstring); ``beta > 0``, array_like.
        """
        beta = np.asarray(beta, dtype=float)
        z0 = beta * self._e[0]
        if math.isinf(self.h_left):
            X, F = np.zeros_like(beta), z0
        else:
            norm = np.hypot(z0, self.h_left)
            X, F = z0 / norm, self.h_left * z0 / norm
        for tau, e, k, t in zip(self._tau, self._e, self.k, self.thickness):
            c, s = np.cos(beta * tau), np.sin(beta * tau)
            X, F = c * X + (t / k) * _sinc(beta * tau) * F, -beta * e * s * X + c * F
        if math.isinf(self.h_right):
            return X
        return (F + self.h_right * X) / np.hypot(beta * self._e[-1], self.h_right)

    def eigenvalues(self, n):
        """The first ``n`` eigenvalues ``beta_n`` (1/sqrt(s)); the decay of mode ``n`` is ``exp(-beta_n^2 t)``."""
        self._extend(int(n))
        return self._beta[: int(n)].copy()

    def _extend(self, n):
        """Find and cache modes ``0 .. n-1`` (eigenvalues, normalised ``A, B``, ``c_n``, ``int rho_c X_n``)."""
        have = self._beta.size
        if n <= have or self.insulated:
            return
        n_layers, tau = self.k.size, self.tau
        step = np.pi / (20 * tau)
        hi = (n + 1 + (n_layers + 1) / 2) * np.pi / tau  # beyond beta_{n-1} by the density bound
        grid = np.arange(0.0, hi + 2 * step, step)
        g = self._phase(grid)[0]
        targets = np.pi * np.arange(have, n)
        cell = np.searchsorted(g, targets, side="left")  # g[cell - 1] < n pi <= g[cell]
        if cell.min() < 1 or cell.max() >= grid.size:
            raise RuntimeError("eigenvalue scan did not bracket every root (the phase is not monotone?)")
        # the bracket is widened by a cell each way: the root may sit on a grid point, where the scalar and
        # the vectorised phase may round to different sides of n pi
        lo, hi = grid[np.maximum(cell - 2, 0)], grid[np.minimum(cell + 1, grid.size - 1)]
        xtol, rtol = 1e-15 / tau, 4 * np.finfo(float).eps
        beta = np.array(
            [brentq(lambda v, m=m: self._g(v) - m, a, b, xtol=xtol, rtol=rtol) for m, a, b in zip(targets, lo, hi)]
        )
        index = np.arange(have, n)
        low, high = index - (n_layers - 1) / 2, index + 1 + (n_layers - 1) / 2
        density = beta * tau / np.pi
        if np.any(density <= low - 1e-9) or np.any(density >= high + 1e-9) or np.any(np.diff(beta) <= 0):
            raise RuntimeError("eigenvalues break the asymptotic density bound: a root was missed or repeated")
        # eigenfunctions, per layer X = A cos(w xi) + B sin(w xi), xi = x - x_i
        _, phi, R = self._phase(beta)
        A, B = R * np.cos(phi), R * np.sin(phi)
        y = np.outer(beta, self._tau)  # w t per layer
        t, C = self.thickness, self.rho_c
        # int_0^t cos^2, sin^2, sin cos of (w xi) d xi
        cc = t * (1 - (2 * y) ** 2 * _s3(2 * y) / 2)
        ss = t * (2 * y) ** 2 * _s3(2 * y) / 2
        sc = t * y * _sinc(y) ** 2 / 2
        norm = np.sqrt(np.sum(C * (A**2 * cc + B**2 * ss + 2 * A * B * sc), axis=1))
        A, B = A / norm[:, None], B / norm[:, None]
        # int_0^t cos, sin, xi cos, xi sin of (w xi) d xi
        ic0 = t * _sinc(y)
        is0 = t * y * _sinc(y / 2) ** 2 / 2
        ic1 = t**2 * (_sinc(y) - _sinc(y / 2) ** 2 / 2)
        is1 = t**2 * y * _f3(y)
        if self.steady is None:
            a, b = np.zeros(n_layers), np.zeros(n_layers)
        else:  # T0 - T_s = a_i + b_i xi in layer i
            a = self.T0 - self.steady.T_interfaces[:-1]
            b = self.steady.q / self.k
        heat = np.sum(C * (A * ic0 + B * is0), axis=1)
        c = np.sum(C * (a * (A * ic0 + B * is0) + b * (A * ic1 + B * is1)), axis=1)
        self._beta = np.concatenate([self._beta, beta])
        self._A, self._B = np.vstack([self._A, A]), np.vstack([self._B, B])
        self._c, self._heat = np.concatenate([self._c, c]), np.concatenate([self._heat, heat])

    def n_terms(self, t_min, tol=1e-12, max_terms=2000):
        """Terms kept for times ``>= t_min > 0``: every ``n`` with ``exp(-beta_n^2 t_min) >= tol``, plus one.

        The neglected tail is then below about ``tol`` times the scale ``max |T0 - T_s|`` (the
        coefficients ``c_n X_n`` fall off like ``1/n``). Capped at ``max_terms``, with a warning.
        """
        if not 0 < tol < 1:
            raise ValueError(f"tol: expected 0 < tol < 1, got {tol!r}")
        if self.insulated:
            return 0
        beta_cut = math.sqrt(-math.log(tol) / t_min)
        n = max(math.floor(self._g(beta_cut) / math.pi) + 2, 1)
        if n > max_terms:
            warnings.warn(
                f"slab series: {n} terms needed at t = {t_min:g} for tol = {tol:g}, using max_terms = {max_terms}",
                RuntimeWarning,
                stacklevel=3,
            )
            n = int(max_terms)
        return n

    # -- fields -----------------------------------------------------------------------------------

    def _positions(self, x):
        x = np.atleast_1d(np.asarray(x, dtype=float))
        if x.ndim != 1:
            raise ValueError(f"x: expected a scalar or 1-D array, got shape {x.shape}")
        L = self.length
        if np.any(~((x >= -1e-12 * L) & (x <= L * (1 + 1e-12)))):
            raise ValueError(f"x: every position must lie in [0, {L}]")
        return np.clip(x, 0.0, L)

    @staticmethod
    def _times(t):
        t = np.asarray(t, dtype=float)
        scalar = t.ndim == 0
        t = np.atleast_1d(t)
        if t.ndim != 1:
            raise ValueError(f"t: expected a scalar or 1-D array, got shape {t.shape}")
        if not np.all(t >= 0):  # also rejects nan
            raise ValueError("t: every time must be >= 0")
        return t, scalar

    def T_steady(self, x):
        """The steady profile ``T_s(x)`` (``T0`` when both faces are insulated)."""
        x = self._positions(x)
        return np.full(x.shape, self.T0) if self.steady is None else self.steady.T(x)

    def modes(self, x, n):
        """Orthonormal eigenfunctions ``X_0 .. X_{n-1}`` at ``x``, shape ``(n, len(x))``."""
        x = self._positions(x)
        self._extend(n)
        layer = np.clip(np.searchsorted(self.interfaces, x, side="right") - 1, 0, self.k.size - 1)
        xi = x - self.interfaces[layer]
        arg = self._beta[:n, None] * self._slow[layer] * xi
        return self._A[:n, layer] * np.cos(arg) + self._B[:n, layer] * np.sin(arg)

    def coefficients(self, n):
        """The series coefficients ``c_0 .. c_{n-1}`` of the orthonormal ``X_n``: ``c_n = int rho_c (T0 - T_s) X_n dx``."""
        self._extend(n)
        return self._c[:n].copy()

    def T(self, x, t, *, tol=1e-12, max_terms=2000):
        """Temperature at positions ``x`` and times ``t``.

        Returns shape ``(len(t), len(x))`` for array ``t``, ``(len(x),)`` for a scalar. At ``t = 0`` it
        is the initial field: ``T0``, but the face temperature on a Dirichlet face. The series is cut by
        :meth:`n_terms` at the smallest positive time.
        """
        x = self._positions(x)
        t, scalar = self._times(t)
        out = np.empty((t.size, x.size))
        out[:] = self.T_steady(x)
        start = np.full(x.size, self.T0)
        if math.isinf(self.h_left):
            start[x == 0] = self.T_left
        if math.isinf(self.h_right):
            start[x == self.length] = self.T_right
        live = t > 0
        out[~live] = start
        if live.any() and not self.insulated:
            tl = t[live]
            n = self.n_terms(tl.min(), tol, max_terms)
            self._extend(n)
            amp = np.exp(-np.outer(tl, self._beta[:n] ** 2)) * self._c[:n]
            width = max(1, _CHUNK // n)
            rows = np.flatnonzero(live)
            for s in range(0, x.size, width):
                out[rows, s : s + width] += amp @ self.modes(x[s : s + width], n)
        return out[0] if scalar else out

    def stored_heat(self, t, *, tol=1e-12, max_terms=2000):
        """Heat content ``int_0^L rho_c T dx`` (J/m^2) at times ``t``, from the series term by term.

        ``int rho_c T_s dx + sum_n c_n exp(-beta_n^2 t) int rho_c X_n dx``; exactly
        ``T0 sum rho_c_i t_i`` at ``t = 0``. Shape of ``t``.
        """
        t, scalar = self._times(t)
        C, dx = self.rho_c, self.thickness
        start = self.T0 * float(np.sum(C * dx))
        if self.steady is None:
            out = np.full(t.size, start)
        else:
            T_int = self.steady.T_interfaces
            out = np.full(t.size, float(np.sum(C * dx * (T_int[:-1] + T_int[1:]) / 2)))
            live = t > 0
            out[~live] = start
            if live.any():
                n = self.n_terms(t[live].min(), tol, max_terms)
                self._extend(n)
                out[live] += np.exp(-np.outer(t[live], self._beta[:n] ** 2)) @ (self._c[:n] * self._heat[:n])
        return out[0] if scalar else out


def slab_transient(x, t, *, k, rho_c, thickness, left, right, T0=0.0, tol=1e-12, max_terms=2000):
    """Exact ``T(x, t)`` of a layered slab from a uniform ``T0``; see :class:`LayeredSlab`.

    Parameters
    ----------
    x, t : array_like
        Positions in ``[0, L]`` and times ``>= 0`` (scalars or 1-D).
    k, rho_c, thickness : array_like
        Per layer, layer 0 at ``x = 0``.
    left, right : tuple
        ``("dirichlet", T)``, ``("convection", h, T_fluid)`` or ``("neumann",)``.
    T0 : float
        Initial temperature.
    tol, max_terms : float, int
        Series cut (:meth:`LayeredSlab.n_terms`).

    Returns
    -------
    numpy.ndarray
        Shape ``(len(t), len(x))``, or ``(len(x),)`` for a scalar ``t``.
    """
    slab = LayeredSlab(k=k, rho_c=rho_c, thickness=thickness, left=left, right=right, T0=T0)
    return slab.T(x, t, tol=tol, max_terms=max_terms)


def slab_stored_heat(t, *, k, rho_c, thickness, left, right, T0=0.0, tol=1e-12, max_terms=2000):
    """Exact heat content ``int rho_c T dx`` (J/m^2) of a layered slab; see :meth:`LayeredSlab.stored_heat`."""
    slab = LayeredSlab(k=k, rho_c=rho_c, thickness=thickness, left=left, right=right, T0=T0)
    return slab.stored_heat(t, tol=tol, max_terms=max_terms)
