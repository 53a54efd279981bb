"""Finite-element yardsticks: independent solvers of the same problems, to judge cpsph's numbers against.

scikit-fem (hexahedra and tetrahedra), pyamg and tetgen are imported inside the functions that need them,
so importing this package loads none of them; cpsph itself never imports it (the notebooks, the tests and
``cpsph bench-steady`` do). The public interface:

- :func:`solve_box` (:mod:`.box`): the built-in box cases on their own lattice, Q1 or Q2, Crank-Nicolson,
  with E2 against the case's exact solution;
- :func:`steady_box` (:mod:`.steady`): a steady box with every face type, decoupled from the case format;
- :func:`solve_case_steady` (:mod:`.case`) and :func:`solve_case_transient` (:mod:`.transient`): any box
  case as it is, materials and boundary regions included, on meshes aligned with the material planes, with
  the per-region flows and per-material heat that cpsph reports;
- :func:`solve_surface` and :func:`mesh_surface` (:mod:`.tet`): P1 or P2 tetrahedra on a tetgen mesh of a
  closed surface, steady or transient, with the same reports.
"""

from .box import FemResult
from .box import solve as solve_box
from .case import CaseSteadyResult, solve_case_steady
from .steady import SteadyResult, steady_box
from .tet import TetResult, mesh_surface
from .tet import solve as solve_surface
from .transient import CaseTransientResult, solve_case_transient

__all__ = [
    "CaseSteadyResult",
    "CaseTransientResult",
    "FemResult",
    "SteadyResult",
    "TetResult",
    "mesh_surface",
    "solve_box",
    "solve_case_steady",
    "solve_case_transient",
    "solve_surface",
    "steady_box",
]
