"""The schemes, as one registry of small records: what the layers above ask of a scheme by name.

Each :class:`Scheme` says how many passes its right-hand side takes, how its weights are built (the
family, which both storage paths dispatch on), how it discretises the convection term ``a . grad T``
(``a = grad k / (rho c)``), its spatial order on the box cases, and its explicit-step constant ``C``: the
spectral radius of its operator on an interior-dominated lattice is about ``C kappa / d0^2`` (kappa =
k / (rho c)), so the paper's predictor-corrector is stable for ``dt <= 2 d0^2 / (C kappa)``.
``docs/method.md`` gives the equations; ``docs/architecture.md`` says where a new scheme goes.

Pure data: imports nothing of the package, so every layer may read it (case validation, both storage
paths, the benchmark, the tests).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Scheme:
    name: str
    passes: int  # 1: one scalar weight per pair (L_ij); 2: gradient q = G T, then the divergence of q
    weights: str  # the family of weight builders: "kernel" | "corrected" | "moment" | "conservative"
    convection: str  # "kernel" | "moment" (in the one pass), "central" (a . q_i), "upwind" (one-sided columns),
    # "flux" (none: the pair fluxes' harmonic-mean k holds grad k . grad T)
    order: float  # observed spatial order of E2 on the smooth box cases (tests check slopes from both sides, +-0.15)
    explicit_constant: float  # rho(M) ~ C kappa / d0^2, measured (tests/test_schemes.py checks it to 15%)
    degree: int = 0  # "moment": the polynomial degree the fit reproduces
    blend: bool = False  # takes the stabilising blend with the compact Laplacian (run.sigma)
    summary: str = ""


SCHEMES = {
    s.name: s
    for s in (
        # Measured. order: the slope of log E2 against log d0 at t = 0.1 (cpsph.run; dt = 5e-4 on dirichlet-constant,
        # "auto" on neumann-cube), over n = 11, 16, 21, 26, 31; the value is the asymptotic one of both cases, the
        # per-case slopes are below. explicit_constant: rho(M) d0^2 / kappa on dirichlet-constant (kappa = 0.1),
        # dense eigen-solve at n = 15, power iteration (200 steps, converged) at n = 21: they agree to 1%, C is
        # a property of the interior stencil, not of the size. Blend off (sigma = 0).
        #
        # sph: E2 converges at less than first order. dirichlet-constant 0.82 (n = 21, 31; pairwise 0.53, 0.71, 0.80,
        # 0.85 from n = 11: still rising), neumann-cube 0.88-0.89 (steady from n = 11): the truncated kernel's
        # Laplacian is inconsistent at the faces. C: 3.767 (n = 15), 3.767 (n = 21).
        Scheme("sph", 1, "kernel", "kernel", 0.85, 3.77,
               summary="traditional SPH: Brookshaw Laplacian, uncorrected kernel gradient"),
        # fo-ssph = cpsph on constant k (no convection term): dirichlet-constant 1.93 (n = 21, 26, 31; pairwise 1.56,
        # 1.76, 1.90, 1.96 from n = 11), neumann-cube 1.98 (1.96-2.02 pairwise). C: 0.700 (n = 15), 0.695 (n = 21):
        # the two-pass Laplacian's stencil is twice as wide, its largest eigenvalue 17x smaller than a 7-point one's.
        Scheme("fo-ssph", 2, "corrected", "central", 2.0, 0.70, blend=True,
               summary="first-order corrected gradient, two-pass Laplacian, central convection"),
        Scheme("cpsph", 2, "corrected", "upwind", 2.0, 0.70, blend=True,
               summary="fo-ssph with upwind convection (the paper's scheme)"),
        # taylor2: dirichlet-constant 1.91 (n = 21, 26, 31; pairwise 1.81 ... 1.92), neumann-cube 2.02-2.04.
        # C: 2.607 (n = 15), 2.604 (n = 21).
        Scheme("taylor2", 1, "moment", "moment", 2.0, 2.61, degree=2,
               summary="Taylor-corrected weights exact for quadratics, one pass"),
        # taylor4: neumann-cube 3.96-4.00 (quartic fits at every row, mirrors); dirichlet-constant pre-asymptotic, 3.71
        # (n = 21, 26, 31; pairwise 3.10, 3.49, 3.67, 3.75 from n = 11, rising), most likely from the quadratic rows
        # of the QUADRATIC_LAYERS next to a Dirichlet face (cpsph.discretise.taylor). C: 5.638 (n = 15), 5.662 (n = 21).
        Scheme("taylor4", 1, "moment", "moment", 4.0, 5.65, degree=4,
               summary="Taylor-corrected weights exact for quartics, one pass"),
        # conservative: symmetric pair weights a_ij = a_ji (pairwise fluxes, the total heat conserved to round-off)
        # corrected to be exact for linear fields (cpsph.discretise.conservative); the general path only. On
        # the smooth box cases the weights are the dual cells' two-point fluxes (the 7-point stencil,
        # cpsph.discretise.cell_fluxes, docs/method.md 8c): order neumann-cube 2.08 (n = 11, 16, 21), C 11.7
        # (n = 15, 21; the 7-point Laplacian's 12). The least-norm weights (parts, materials; 8a): C 3.39 at
        # n = 15, order 2.05 on neumann-cube with the second moments off its flux rows.
        Scheme("conservative", 1, "conservative", "flux", 2.0, 11.7,
               summary="symmetric pair fluxes corrected to be exact for linear fields (conserves heat)"),
    )
}  # fmt: skip
METHODS = tuple(SCHEMES)
ONE_PASS = tuple(name for name, s in SCHEMES.items() if s.passes == 1)
DEFAULT = "cpsph"


def scheme(name: str) -> Scheme:
    """The registry entry of ``name`` (KeyError for an unknown name: case validation refuses it first)."""
    return SCHEMES[name]
