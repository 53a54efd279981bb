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
    weights: str  # the family of weight builders: "kernel" | "corrected" | "moment"
    convection: str  # "kernel" | "moment" (in the one pass), "central" (a . q_i), "upwind" (one-sided columns)
    order: float  # spatial order of E2 on the smooth box cases (tests check it from both sides, +-0.15)
    explicit_constant: float  # rho(M) ~ C kappa / d0^2 (a test measures it)
    degree: int = 0  # "moment": the polynomial degree the fit reproduces
    blend: bool = False  # takes the stabilising blend with the compact Laplacian (run.sigma)
    summary: str = ""


SCHEMES = {
    s.name: s
    for s in (
        Scheme("sph", 1, "kernel", "kernel", 0.0, 4.0,
               summary="traditional SPH: Brookshaw Laplacian, uncorrected kernel gradient"),
        Scheme("fo-ssph", 2, "corrected", "central", 2.0, 8.0, blend=True,
               summary="first-order corrected gradient, two-pass Laplacian, central convection"),
        Scheme("cpsph", 2, "corrected", "upwind", 2.0, 8.0, blend=True,
               summary="fo-ssph with upwind convection (the paper's scheme)"),
        Scheme("taylor2", 1, "moment", "moment", 2.0, 12.0, degree=2,
               summary="Taylor-corrected weights exact for quadratics, one pass"),
        Scheme("taylor4", 1, "moment", "moment", 4.0, 16.0, degree=4,
               summary="Taylor-corrected weights exact for quartics, one pass"),
    )
}  # fmt: skip
METHODS = tuple(SCHEMES)
ONE_PASS = tuple(name for name, s in SCHEMES.items() if s.passes == 1)
DEFAULT = "cpsph"


def scheme(name: str) -> Scheme:
    """The registry entry of ``name`` (KeyError for an unknown name: case validation refuses it first)."""
    return SCHEMES[name]
