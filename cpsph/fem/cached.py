"""The finite-element yardsticks' answers as JSON records, kept beside the run cache, so that a notebook
computes each FEM solution once, as it does each cpsph run (:func:`cpsph.runner.cache.cached_json`).

A record holds what the notebooks compare, never the mesh or the fields: per snapshot the regions' reports
(area, flow, surface temperatures: :class:`~cpsph.fem.case.RegionFlow` as a dict), the materials' (where the
solver reports them), dE/dt, the stored heat and the balance; the time grid of a transient; T sampled at
named point sets; the timings, the dofs and the solver. Its name keys the case (its fingerprint and the code
version, :func:`cpsph.runner.cache.key`), the element order, the mesh spacing, the solver, the time step and
a digest of the data given beside the case (coefficients, initial field, output times: a callable by its
``repr``, so never reused across processes) and of the sampled points, so any change of those computes
again.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json

import numpy as np

from ..runner.cache import cached_json, key


def snapshot_record(s) -> dict:
    """A :class:`~cpsph.fem.case.Snapshot` as JSON: ``regions`` and ``materials`` (name -> the report's
    fields), ``rate`` (dE/dt), ``stored`` (the heat held, E = (rho c T, 1)), ``balance`` (the flows + the
    sources - the rate, W) and ``imbalance`` (the balance relative to the largest of them)."""
    return {"regions": {n: dataclasses.asdict(r) for n, r in s.regions.items()},
            "materials": {n: dataclasses.asdict(m) for n, m in s.materials.items()}, "rate": s.rate,
            "stored": s.stored, "balance": s.balance, "imbalance": s.imbalance}  # fmt: skip


def _common(f, order, solver) -> dict:
    return dict(order=order, solver=solver, timings=f.timings, total_s=f.total_s, dofs=f.dofs)


def _transient(f) -> dict:
    return {"times": f.times, "steps": f.steps, "dt": f.dt, "snapshots": [snapshot_record(s) for s in f.snapshots]}


def points_digest(samples: dict | None, data=None) -> str:
    """12 hex digits of SHA-256 over the sample sets' names and points (float64, C order) and ``data`` (as
    JSON, anything else by its ``repr``); "" for neither."""
    if not samples and data is None:
        return ""
    h = hashlib.sha256(json.dumps(data, default=repr).encode() if data is not None else b"")
    for name in sorted(samples or {}):
        h.update(name.encode() + b"\0" + np.ascontiguousarray(samples[name], dtype=np.float64).tobytes())
    return h.hexdigest()[:12]


def cached_surface(case, surface, *, order: int, spacing: float, k, rho_c, T0=0.0, solver: str = "auto",
                   times=None, dt=None, scheme: str = "cn", samples: dict | None = None, meshes: dict | None = None,
                   merge: bool = True, directory=None) -> dict:  # fmt: skip
    """:func:`cpsph.fem.tet.solve` on ``surface`` with ``case.boundary``'s regions, P``order`` on a tetgen
    mesh of ``spacing`` (:func:`cpsph.fem.tet.mesh_surface`, coplanar facets merged unless ``merge=False``),
    as a record (module docstring), computed once.

    Steady when ``times`` is None, else the transient from ``T0`` to the output ``times`` with the step ``dt``
    (``scheme``: "cn" or "euler"). ``samples``: name -> points (M, 3) where T is sampled (the steady state,
    or the last output), stored as ``record["samples"][name]``. ``meshes``: a dict (spacing -> mesh) the
    meshes are kept in and reused from, within a process; a record read back meshes nothing. The record:
    steady, :func:`snapshot_record` of the state; transient, ``times``, ``steps``, ``dt`` and ``snapshots``
    (one record per output); both with ``order``, ``spacing``, ``solver`` (the one "auto" chose),
    ``timings``, ``total_s``, ``dofs``, ``nodes``, ``elements`` and ``from_cache``."""
    from . import tet

    steady = times is None
    kind = "steady" if steady else f"transient-{scheme}-dt{dt:g}"
    digest = points_digest(samples, [k, rho_c, T0, times])
    name = f"fem-tet-{key(case)}-p{order}-{spacing:g}-{solver}-{kind}{'-merged' if merge else ''}-{digest}"

    def compute():
        cache = {} if meshes is None else meshes
        if spacing not in cache:
            cache[spacing] = tet.mesh_surface(surface, spacing=spacing, merge=merge)
        mesh = cache[spacing]
        common = dict(k=k, rho_c=rho_c, T0=T0, order=order, mesh=mesh, solver=solver)
        if steady:
            f = tet.solve(surface, case.boundary, **common)
            out = snapshot_record(f.state)
        else:
            f = tet.solve(surface, case.boundary, steady=False, times=times, dt=dt, scheme=scheme, **common)
            out = _transient(f)
        if samples:
            last = None if steady else len(f.snapshots) - 1
            out["samples"] = {n: tet.sample(f, p, index=last).tolist() for n, p in samples.items()}
        return out | _common(f, order, f.solver) | dict(spacing=spacing, nodes=len(mesh[0]), elements=f.elements)

    return cached_json(name, compute, directory=directory)


def cached_case(case, *, order: int, solver: str, times=None, dt=None, extra=None, tag: str = "",
                directory=None) -> dict:  # fmt: skip
    """A box case as it is, Q``order`` on meshes aligned with its materials (:func:`cpsph.fem.case.solve_case_steady`,
    or with ``times`` the transient :func:`cpsph.fem.transient.solve_case_transient` with the step ``dt``), as a
    record (module docstring), computed once. ``extra(result) -> dict``: more of the solution to keep (e.g. T
    on planes), named by ``tag`` in the record's name. The record: steady, :func:`snapshot_record` of the
    state; transient, ``times``, ``steps``, ``dt`` and ``snapshots``; both with ``order``, ``solver``,
    ``timings``, ``total_s``, ``dofs`` and ``from_cache``."""
    from .case import solve_case_steady
    from .transient import solve_case_transient

    kind = "steady" if times is None else f"transient-dt{dt:g}"
    name = f"fem-case-{key(case)}-q{order}-{solver}-{kind}{tag}"

    def compute():
        if times is None:
            f = solve_case_steady(case, order=order, solver=solver)
            out = snapshot_record(f.state)
        else:
            f = solve_case_transient(case, order=order, dt=dt, times=times, solver=solver)
            out = _transient(f)
        return out | (extra(f) if extra is not None else {}) | _common(f, order, solver)

    return cached_json(name, compute, directory=directory)


def time_parts(record: dict) -> dict:
    """A record's wall time by part: ``meshing``, ``assembly`` and ``solve`` (factorisations or AMG set-up,
    solves or steps, and the reports), in seconds."""
    t = record["timings"]
    return {"meshing": t["mesh"], "assembly": t["assemble"], "solve": t["setup"] + t["solve"] + t["report"]}


def cached_box(case, *, order: int, solver: str = "direct", dt=None, tag: str = "", directory=None):
    """A built-in box case on its own lattice, Q``order`` and Crank-Nicolson (:func:`cpsph.fem.box.solve`),
    its :class:`~cpsph.fem.box.FemResult` (E2 and the maximum error at the outputs, the timings) kept as JSON
    and computed once. ``dt`` None: the module's default step; ``tag`` names any other choice the caller made
    (e.g. how it chose ``dt``)."""
    from .box import FemResult, solve

    name = f"fem-{key(case)}-q{order}-{solver}{tag}" + (f"-dt{dt!r}" if dt is not None else "")
    record = cached_json(name, lambda: dataclasses.asdict(solve(case, order=order, solver=solver, dt=dt)),
                         directory=directory)  # fmt: skip
    record.pop("from_cache")
    return FemResult(**record)
