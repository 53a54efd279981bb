"""The time integrators, as one registry of small records: what the layers above ask of one by name.

Each :class:`Stepper` says its order in dt, whether it is explicit, the real stability interval of an
explicit polynomial (``|dt lambda| <= radius`` on the negative real axis), how many explicit steps
``dt = "auto"`` takes per step (``auto_factor``), whether it needs the spectral radius to choose its
stages, and whether it runs on several MPI ranks. The closures that advance a field are built in
:mod:`cpsph.integrate`; case validation, the set-up's refusals, the time-step study and the CLI read
these records. Pure data: imports nothing of the package, so every layer may read it.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Stepper:
    name: str
    order: float  # in dt: the time-step study's formal order
    explicit: bool
    auto_factor: float  # dt = "auto": this many times the explicit limit 2 / rho (times run.safety)
    stability_radius: float | None = None  # a fixed amplification polynomial's real stability interval
    needs_radius: bool = False  # its stage count comes from the spectral radius
    mpi: bool = True  # runs on several ranks
    summary: str = ""


STEPPERS = {
    s.name: s
    for s in (
        Stepper("pc", 2.0, True, 1.0, stability_radius=2.0,
                summary="the paper's predictor-corrector (explicit midpoint rule)"),
        Stepper("rkc", 2.0, True, 20.0, needs_radius=True,
                summary="Runge-Kutta-Chebyshev, second order, stages from the spectral radius"),
        Stepper("cn", 2.0, False, 20.0, mpi=False,
                summary="Crank-Nicolson, linearly implicit, matrix-free GMRES (one process)"),
    )
}  # fmt: skip
NAMES = tuple(STEPPERS)
ON_RANKS = tuple(name for name, s in STEPPERS.items() if s.mpi)


def stepper(name: str) -> Stepper:
    """The registry entry of ``name`` (KeyError for an unknown name: case validation refuses it first)."""
    return STEPPERS[name]
