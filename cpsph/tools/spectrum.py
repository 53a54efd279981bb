"""The spectrum of the semi-discrete operator ``dT/dt = M T + b``: rightmost eigenvalues and spectral radius.

A positive real part is a mode that grows whatever the time step: a spatial instability, which no time
integrator cures (docs/method.md section 5). The spectral radius sets the explicit step: the paper's
predictor-corrector (explicit midpoint, amplification ``1 + z + z^2/2``) is stable where
``|1 + z + z^2/2| <= 1`` for ``z = dt lambda`` at every decaying eigenvalue.

M acts on the particles that are not Dirichlet (a Dirichlet value is data, its perturbation is zero). It is
applied matrix-free through the solver's own right-hand side, so the spectrum is that of exactly the code
that runs: for up to ``DENSE_MAX`` free particles it is assembled column by column and solved densely
(``numpy.linalg.eigvals``); above that, ARPACK (``scipy.sparse.linalg.eigs``) finds the rightmost
eigenvalues (``which="LR"``) and the largest in magnitude.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse.linalg import ArpackNoConvergence, LinearOperator, eigs

from ..discretise.particles import make_particles
from ..problem.case import Case
from ..solve.explicit import amplification
from ..system import make_system

DENSE_MAX = 4000


def operator(system):
    """M restricted to the free particles, as a function of a vector over them."""
    free = np.flatnonzero(system.free[: system.n_rows])
    full = np.zeros(system.N)
    out = np.zeros(system.N)

    def matvec(v):
        full[:] = 0.0
        full[free] = np.real(v)
        system.homogeneous(full, out)
        return out[free].copy()

    return free, matvec


def dense_matrix(system) -> np.ndarray:
    free, matvec = operator(system)
    A = np.empty((len(free), len(free)))
    e = np.zeros(len(free))
    for k in range(len(free)):
        e[k] = 1.0
        A[:, k] = matvec(e)
        e[k] = 0.0
    return A


def stable_dt(eigenvalues, integrator="pc") -> float:
    """Largest dt with |R(dt lambda)| <= 1 at every eigenvalue with Re lambda <= 0 (bisection)."""
    lam = np.asarray(eigenvalues)
    lam = lam[lam.real <= 0]
    lam = lam[np.abs(lam) > 0]
    if len(lam) == 0:
        return float("inf")
    R = amplification(integrator)
    hi = 4.0 / np.abs(lam).max()
    lo = 0.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if np.all(np.abs(R(mid * lam)) <= 1 + 1e-12):
            lo = mid
        else:
            hi = mid
    return lo


def analyse(case: Case, k: int = 6) -> dict:
    """Rightmost ``k`` eigenvalues, spectral radius, their values scaled by (k/c)max/d0^2, and the stable dt."""
    particles = make_particles(case)
    system = make_system(case, particles)
    free, matvec = operator(system)
    if not len(free):
        from ..errors import CaseError

        raise CaseError("boundary", "every particle is held (dirichlet): the operator acts on no free particle")
    scale = float(np.max(system.kc)) / particles.d0**2
    if len(free) <= DENSE_MAX:
        lam = np.linalg.eigvals(dense_matrix(system))
        order = np.argsort(-lam.real)
        rightmost = lam[order[:k]]
        radius = float(np.abs(lam).max())
        dt = stable_dt(lam)
        solver = "dense"
    else:
        A = LinearOperator((len(free), len(free)), matvec=matvec, dtype=float)
        k = min(k, len(free) - 2)  # ARPACK finds fewer than n - 1
        try:
            rightmost = eigs(A, k=k, which="LR", tol=1e-8, maxiter=20000, return_eigenvectors=False)
        except ArpackNoConvergence as exc:
            rightmost = exc.eigenvalues
        rightmost = rightmost[np.argsort(-rightmost.real)]
        radius = float(np.abs(eigs(A, k=1, which="LM", tol=1e-6, return_eigenvectors=False)).max())
        dt = 2.0 / radius
        solver = "arpack"
    max_real = float(rightmost.real.max())
    return {
        "case": case.name,
        "method": case.method,
        "upwind": case.upwind,
        "sigma": case.sigma,
        "n": particles.n,
        "free": int(len(free)),
        "solver": solver,
        "rightmost": [[float(z.real), float(z.imag)] for z in rightmost],
        "max_real": max_real,
        "spectral_radius": radius,
        "scale": scale,
        "scaled_max_real": max_real / scale,
        "scaled_spectral_radius": radius / scale,
        "dt_stable": dt,
        "dt_stable_scaled": dt * scale,
    }


def add_arguments(parser):
    from ..problem.case import UPWIND
    from ..schemes import METHODS

    parser.add_argument("case", help="built-in case name or path to a .toml file")
    from .args import number, positive_int, ranged

    parser.add_argument(
        "--n", type=positive_int, help="particles along the longest edge (cylinder: across the diameter)"
    )
    parser.add_argument("--method", choices=METHODS)
    parser.add_argument("--upwind", choices=UPWIND)
    parser.add_argument("--sigma", type=number, help="stabilising blend fraction (0 = none)")
    parser.add_argument("--k", type=ranged(1, 1000, integer=True), default=6,
                        help="how many rightmost eigenvalues (1 to 1000)")  # fmt: skip
    parser.add_argument("--json", action="store_true")


def run(args) -> int:
    from ..problem.case import load_case
    from ..runner.guards import guard_memory

    case = load_case(args.case, n=args.n, method=args.method, upwind=args.upwind, sigma=args.sigma, path="general")
    guard_memory(case)
    out = analyse(case, args.k)
    if args.json:
        import json

        print(json.dumps(out))
        return 0
    print(
        f"{out['case']} ({out['method']}, sigma {out['sigma']}), n = {out['n']}, {out['free']} free particles, "
        f"{out['solver']} eigen-solve"
    )
    print(f"  spectral radius {out['spectral_radius']:.6g} = {out['scaled_spectral_radius']:.4f} (k/c)max/d0^2")
    print(
        f"  rightmost real part {out['max_real']:.6g} = {out['scaled_max_real']:+.3e} (k/c)max/d0^2"
        + ("  (a growing mode)" if out["max_real"] > 1e-8 * out["spectral_radius"] else "")
    )
    for re, im in out["rightmost"]:
        print(f"    {re:+.6e} {im:+.6e}i")
    print(f"  stable explicit step (pc): {out['dt_stable']:.4g} = {out['dt_stable_scaled']:.3f} d0^2/(k/c)max")
    return 0
