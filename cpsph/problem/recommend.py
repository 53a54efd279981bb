"""The scheme ``run.method = "auto"`` stands for: the one that won, measured, on parts like the case's
(docs/method.md, "Which scheme: method = auto").

- **A part** (a domain filled from a surface or a constructive shape), **material regions** or a
  **tensor k**: ``conservative``, while the particle count (estimated from the domain's volume over
  ``d0^3``) is at most :data:`CONSERVATIVE_MAX`. Its pair fluxes conserve heat, so the flows balance with
  no defect and the levels are right: the heat sink's convective mean exact (59.633 C) where ``taylor2``
  sits 3.4 K low, the bracket with no particle below the air's 20 C (``taylor2`` 19.82 C), notebook 08's
  wall within 0.4% of FEM Q2's inside flow at 1 cm where ``taylor2`` loses a third of it to its defect;
  and its symmetric operator takes implicit steps (the heat sink's warm-up 7.3 s against ``taylor2``'s
  72 s of explicit steps). Its set-up grows about as N^2 (about 100 s at 30,000 particles), hence the cap;
  above it ``taylor2`` (a tensor k: ``cpsph``, the two-pass scheme that takes one), except on a box whose
  materials are boxes of constant k: there ``conservative`` with ``run.weights = "cells"``, set up in
  seconds, conservative where ``taylor2`` loses a third of notebook 08's heat.
- **A box lattice of one material** (k constant or varying; a tensor: constant and diagonal):
  ``conservative``, whose weights there are the dual cells' two-point fluxes
  (:mod:`cpsph.discretise.cell_fluxes`), set up with no solve: on dirichlet-constant at n = 41 half
  ``taylor2``'s error (E2 1.4e-4 against 2.8e-4) in half its time (0.8 to 1.0 s against 1.6 to 2.1 s), on
  neumann-cube a sixth of its error, on dirichlet-variable (k = x + y + z) an eighteenth (8.3e-8 against
  1.5e-6 at n = 9), on fgm 0.6 times, with every coupling positive (the maximum principle) and the held
  faces' flows second order.
- **A cylinder, or a jittered box, of one isotropic material**: ``taylor2``, on the stencil path where it
  applies (the paper's cases: its errors are a few times below ``cpsph``'s at the same spacing, and a
  step on the stencil path costs what ``cpsph``'s does).
- ``run.sigma > 0`` asks for the blend, which the two-pass schemes take: ``cpsph``.
"""

from __future__ import annotations

CONSERVATIVE_MAX = 40_000  # particles: the conservative set-up's ~N^2 cost stays under about 3 minutes


def recommended(case) -> str:
    """The scheme for ``case`` (its n or spacing checked already), by the rules of the module."""
    if isinstance(case.sigma, (int, float)) and case.sigma > 0:  # a bad sigma is refused after
        return "cpsph"
    tensor = case.k_tensor is not None
    if case.weights != "auto" or (on_cells(case) and case.path != "stencil"):  # run.weights: the conservative
        return "conservative"
    if not (case.domain.curved or case.materials or tensor):
        return "taylor2"
    if estimated_count(case) <= CONSERVATIVE_MAX or material_boxes(case):
        return "conservative"
    return "cpsph" if tensor else "taylor2"


def recommended_weights(case) -> str:
    """The ``run.weights`` that ``method = "auto"`` goes with: "cells" on material boxes above
    :data:`CONSERVATIVE_MAX` (the two-point fluxes: conservative and set up in seconds, first order at a
    bar's edges; docs/materials.md), else the case's own."""
    if case.weights == "auto" and material_boxes(case) and estimated_count(case) > CONSERVATIVE_MAX:
        return "cells"
    return case.weights


def material_boxes(case) -> bool:
    """Whether the case is an unjittered box whose materials are boxes of constant k (no where regions, no
    tensor): what ``run.weights = "cells"`` takes with material regions."""
    if case.domain.generator != "box" or float(case.jitter) != 0.0 or not case.materials or case.k_tensor:
        return False
    regions = all(m.box is not None and m.where is None and m.k.is_constant for m in case.materials)
    return regions and case.k.is_constant


def on_cells(case) -> bool:
    """Whether the conservative scheme takes the two-point fluxes on ``case``'s particles: an unperturbed box
    lattice of one material (a tensor: constant and diagonal). The rule of
    :func:`cpsph.system.conservative.on_cells`, read off the case before its particles exist."""
    if case.domain.generator != "box" or float(case.jitter) != 0.0 or case.materials:  # run.weights "auto"
        return False
    if case.k_tensor is not None:
        return all(c.is_constant for c in case.k_tensor) and all(float(c.sym) == 0.0 for c in case.k_tensor[3:])
    return True  # one isotropic material, k constant or not


def estimated_count(case) -> float:
    """The domain's volume over d0^3: about its particle count (boundary particles aside)."""
    d0 = case.spacing if case.spacing is not None else case.domain.spacing(case.n)
    volume = case.domain.volume
    return float(volume() if callable(volume) else volume) / float(d0) ** 3
