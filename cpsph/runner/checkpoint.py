"""Checkpoints: one file per run directory from which ``cpsph run --restart DIR`` continues bit for bit.

``DIR/checkpoint.npz`` holds the whole field ``T`` (gathered on rank 0 under MPI), the step, the output
segment and the step within it, ``dt`` and the spectral radius, the outputs reached so far (in the run
result's encoding, :mod:`.result`), the case's fingerprint and the code version, and how the run was
started (case and overrides, the case file's path made absolute, so that ``--restart DIR`` works from any
working folder). It is written crash-safely (:mod:`.files`) and read with ``allow_pickle=False``: nothing in
it is ever executed.

A checkpoint is input like a case file: it may be truncated, corrupted or crafted. :func:`load` checks it
member by member before anything uses it (each array's kind, shape and dtype from its header, before its
data are read; the state's and the result's JSON key by key) and refuses what is wrong in one line naming
the member; :func:`check_matches` checks it against the case (fingerprint, code version, which surface file
changed, the output times).

Why rank 0 gathers instead of one file per rank: the integrators keep no state but ``T``, and the field
is N doubles, small beside the operator (about 150 neighbours x 5 doubles per particle), so gathering at
checkpoint times costs little; in return a checkpoint restarts on any number of ranks (each rank takes
its rows, and its halo, from the full field) and is the same file serial and parallel.
"""

from __future__ import annotations

import json
import math
import os
import zipfile
import zlib
from pathlib import Path

import numpy as np

from ..errors import CaseError
from ..problem.case import builtin_names, fingerprint
from ..version import __version__
from .files import commit, tmp_name
from .result import decode, encode

CHECKPOINT = "checkpoint.npz"
FORMAT = 2  # 2: the outputs in the run result's encoding
MAX_JSON = 50_000_000  # characters of the state's or the result's JSON (each output adds a few hundred)
OVERRIDE_NAMES = ("n", "spacing", "method", "upwind", "dt", "t_end", "outputs", "path", "sigma", "integrator", "steady")
BOUNDARY_ARRAYS = {  # optional members: (dtype kind, shape in N and M = the outputs reached)
    "boundary_region": ("i", ("N",)),
    "boundary_normal": ("f", ("N", 3)),
    "boundary_area": ("f", ("N",)),
    "boundary_material": ("i", ("N",)),
    "boundary_flux": ("f", ("M", "N")),
}


def save(directory, *, T, t, step, segment, k, dt, rho, result, meta_extra: dict):
    """Write ``directory/checkpoint.npz`` atomically (rank 0 only)."""
    N = len(T)
    domain = result.case.domain
    meta_extra = dict(meta_extra)
    if isinstance(meta_extra.get("run_args"), dict):
        meta_extra["run_args"] = {**meta_extra["run_args"], "case": _absolute(meta_extra["run_args"].get("case"))}
    state = {
        "format": FORMAT,
        "t": t,
        "step": step,
        "segment": segment,
        "k": k,
        "dt": dt,
        "rho": rho,
        "N": N,
        "case_hash": fingerprint(result.case),
        "version": __version__,
        "case_name": result.case.name,
        **({"surface": domain.source_file} if domain.source_file is not None else {}),
        **meta_extra,
    }
    path = Path(directory) / CHECKPOINT
    tmp = tmp_name(path)
    with open(tmp, "wb") as fh:
        np.savez(fh, T=np.asarray(T, dtype=float), state=np.array(json.dumps(state)), **encode(result, N))
        fh.flush()
        os.fsync(fh.fileno())
    commit(tmp, path)
    return path


def _absolute(case):
    """A case given as a file path, made absolute (a built-in name, or a name that is no file, as it is)."""
    if not isinstance(case, str) or case in builtin_names():
        return case
    try:
        path = Path(case)
        return str(path.resolve()) if path.is_file() else case
    except (OSError, RuntimeError, ValueError):
        return case


class _Bad(Exception):
    """What is wrong with a checkpoint (the member and why), turned into one CaseError by :func:`load`."""


def load(directory) -> dict:
    """The checkpoint in ``directory``: its state (a dict), ``T``, the output ``times`` reached and ``outputs``
    (a function ``case -> Result`` of those outputs). CaseError, one line naming what is wrong, when it is
    absent, unreadable (truncated, empty, a bad CRC), of another format, or any member is not of the kind,
    shape and dtype a checkpoint holds."""
    path = Path(directory) / CHECKPOINT
    try:
        present = path.is_file()
    except OSError as exc:
        raise CaseError("--restart", f"cannot read {str(directory)!r}: {exc.strerror or exc}") from None
    if not present:
        raise CaseError("--restart", f"no checkpoint in {str(directory)!r} (expected {path.name})")
    try:
        out, arrays = _read(path)
    except _Bad as exc:
        raise CaseError("--restart", f"the checkpoint {str(path)!r} is not usable: {exc}") from None
    except (OSError, EOFError, zipfile.BadZipFile, zlib.error, ValueError, KeyError, MemoryError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else " ".join(str(exc).split())[:160]
        raise CaseError(
            "--restart",
            f"cannot read the checkpoint {str(path)!r} ({type(exc).__name__}: {reason or 'empty or truncated'}); "
            "it is damaged: restart from an earlier copy or run again",
        ) from None
    out["outputs"] = lambda case: decode(case, arrays)
    return out


def _read(path: Path):
    """``(state, arrays)`` of the checkpoint at ``path``, every member checked (:class:`_Bad` otherwise)."""
    with zipfile.ZipFile(path) as z:
        members = {name[:-4]: name for name in z.namelist() if name.endswith(".npy")}
        for name in ("state", "T", "x", "fields", "exact", "has_exact", "result"):
            if name not in members:
                raise _Bad(f"it has no member {name!r} (written by another program, or truncated)")
        state = _state(_json(_array(z, members["state"], "U", ()), "state"))
        N = state["N"]
        T = _array(z, members["T"], "f", (N,))
        meta = _result(_json(_array(z, members["result"], "U", ()), "result"))
        M = len(meta["times"])
        arrays = {
            "x": _array(z, members["x"], "f", (N, 3)),
            "fields": _array(z, members["fields"], "f", (M, N)),
            "exact": _array(z, members["exact"], "f", (M, N)),
            "has_exact": _array(z, members["has_exact"], "b", (M,)),
            "result": np.array(json.dumps(meta)),
        }
        for name, (kind, shape) in BOUNDARY_ARRAYS.items():
            if name in members:
                arrays[name] = _array(z, members[name], kind, tuple({"N": N, "M": M}.get(d, d) for d in shape))
        if meta["boundary"] is not None and "boundary_region" not in arrays:
            raise _Bad("the result names boundary regions but the member 'boundary_region' is missing")
        if "boundary_region" in arrays and meta["boundary"] is not None:
            regions = len(meta["boundary"]["names"])
            region = arrays["boundary_region"]
            if len(region) and (region.min() < -1 or region.max() >= regions):
                raise _Bad(f"'boundary_region' holds regions outside -1..{regions - 1}")
    out = dict(state)
    out["T"] = T
    out["times"] = list(meta["times"])
    return out, arrays


def _array(z: zipfile.ZipFile, member: str, kind: str, shape: tuple):
    """The array ``member`` after its header says it is of dtype kind ``kind`` (numpy's: f, i, b, U) and
    shape ``shape``, and its size fits the member (nothing read or allocated before)."""
    name = member[:-4]
    size = z.getinfo(member).file_size
    with z.open(member) as fh:
        version = np.lib.format.read_magic(fh)
        if version == (1, 0):
            header_shape, fortran, dtype = np.lib.format.read_array_header_1_0(fh)
        elif version in ((2, 0), (3, 0)):
            header_shape, fortran, dtype = np.lib.format.read_array_header_2_0(fh)
        else:
            raise _Bad(f"{name!r} is of .npy version {version}")
        if dtype.hasobject or dtype.kind != kind or dtype.fields is not None or dtype.subdtype is not None:
            want = {"f": "floats", "i": "integers", "b": "booleans", "U": "a string"}[kind]
            raise _Bad(f"{name!r} holds {dtype} where a checkpoint holds {want}")
        if kind in "fi" and dtype.itemsize != 8:
            raise _Bad(
                f"{name!r} holds {dtype} where a checkpoint holds 64-bit {'floats' if kind == 'f' else 'integers'}"
            )
        if tuple(header_shape) != tuple(shape):
            raise _Bad(f"{name!r} has shape {tuple(header_shape)}, expected {tuple(shape)}")
        count = math.prod(header_shape)
        if count * dtype.itemsize > size:
            raise _Bad(f"{name!r} declares {count * dtype.itemsize} bytes of data in a member of {size} bytes")
        if kind == "U" and dtype.itemsize > 4 * MAX_JSON:
            raise _Bad(f"{name!r} is longer than {MAX_JSON} characters")
        data = fh.read(count * dtype.itemsize)
        if len(data) != count * dtype.itemsize:
            raise _Bad(f"{name!r} is truncated")
        if fh.read(1):  # also reaches the member's end, where zipfile checks its CRC
            raise _Bad(f"{name!r} has data after its array")
    array = np.frombuffer(data, dtype=dtype).reshape(header_shape, order="F" if fortran else "C")
    return np.array(array, dtype=dtype.newbyteorder("=") if kind != "U" else dtype)


def _json(array, name):
    try:
        value = json.loads(str(array))
    except (ValueError, RecursionError):
        raise _Bad(f"{name!r} is not JSON") from None
    if not isinstance(value, dict):
        raise _Bad(f"{name!r} is a JSON {type(value).__name__}, expected an object")
    return value


def _need(table: dict, key: str, where: str, check, what: str):
    """``table[key]`` when ``check`` accepts it, else :class:`_Bad` naming ``where.key`` and ``what``."""
    if key not in table:
        raise _Bad(f"{where}.{key} is missing ({what})")
    value = table[key]
    if not check(value):
        text = json.dumps(value)[:60] if _plain(value) else type(value).__name__
        raise _Bad(f"{where}.{key} is {text}, expected {what}")
    return value


def _plain(value) -> bool:
    try:
        json.dumps(value)
        return True
    except (TypeError, ValueError, RecursionError):
        return False


def _int(lo=0):
    return lambda v: isinstance(v, int) and not isinstance(v, bool) and lo <= v < 2**63


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _positive(v) -> bool:
    return _finite(v) and v > 0


def _optional(check):
    return lambda v: v is None or check(v)


def _state(state: dict) -> dict:
    """The state's keys checked: kinds and ranges (:class:`_Bad` naming the first key that is wrong)."""
    if state.get("format") != FORMAT:
        raise _Bad(f"checkpoint format {json.dumps(state.get('format'))[:40]}, this code reads {FORMAT}")
    w = "state"
    _need(state, "t", w, _finite, "a finite time")
    _need(state, "step", w, _int(), "an integer >= 0")
    _need(state, "segment", w, _int(), "an integer >= 0")
    _need(state, "k", w, _int(), "an integer >= 0")
    _need(state, "dt", w, _positive, "a time step > 0")
    _need(state, "rho", w, _optional(lambda v: _finite(v) and v >= 0), "a spectral radius >= 0 or null")
    _need(state, "N", w, _int(1), "a particle count >= 1")
    for key in ("case_hash", "version", "case_name"):
        _need(state, key, w, lambda v: isinstance(v, str) and len(v) <= 1000, "a string")
    if "ranks" in state:
        _need(state, "ranks", w, _int(1), "a rank count >= 1")
    for key, check, what in (
        ("every", _int(1), "an integer >= 1 or null"),
        ("seconds", _positive, "a number > 0 or null"),
    ):
        if key in state:
            _need(state, key, w, _optional(check), what)
    if "surface" in state:
        surface = _need(state, "surface", w, lambda v: isinstance(v, dict), "a table {file, digest}")
        for key in ("file", "digest"):
            _need(surface, key, f"{w}.surface", lambda v: isinstance(v, str), "a string")
    run_args = {}
    if "run_args" in state:
        run_args = _need(state, "run_args", w, lambda v: isinstance(v, dict), "a table {case, overrides}")
    if "case" in run_args:
        _need(run_args, "case", f"{w}.run_args", _optional(lambda v: isinstance(v, str) and 0 < len(v) <= 4096),
              "a case name or path, or null")  # fmt: skip
    overrides = run_args.get("overrides", {})
    if not isinstance(overrides, dict):
        raise _Bad(f"{w}.run_args.overrides is {type(overrides).__name__}, expected a table")
    for key, value in overrides.items():
        if key not in OVERRIDE_NAMES:
            raise _Bad(f"{w}.run_args.overrides.{str(key)[:40]} is not an option of cpsph run")
        scalar = value is None or isinstance(value, (str, int, float, bool))
        numbers = isinstance(value, list) and len(value) <= 10_000 and all(_finite(x) for x in value)
        if not (scalar or numbers) or (isinstance(value, str) and len(value) > 1000):
            raise _Bad(f"{w}.run_args.overrides.{key} is not a value cpsph run takes")
    return state


SUMMARY_KEYS = (  # the run summary's keys that decode() reads, with their kinds
    ("dt", _positive, "a time step > 0"),
    ("steps", _int(), "an integer >= 0"),
    ("setup_s", _finite, "a number"),
    ("wall_s", _finite, "a number"),
    ("status", lambda v: v in ("ok", "unstable", "interrupted", "unconverged"), "a run status"),
    ("unstable_at", _optional(_finite), "a time or null"),
    ("spectral_radius", _optional(_finite), "a number or null"),
    ("first_step_s", _finite, "a number"),
    ("reference_s", _finite, "a number"),
    ("ranks", _int(1), "a rank count >= 1"),
)


def _result(meta: dict) -> dict:
    """The result's JSON checked where :func:`cpsph.runner.result.decode` reads it."""
    w = "result"
    times = _need(meta, "times", w, lambda v: isinstance(v, list) and all(_finite(t) for t in v), "a list of times")
    _need(meta, "d0", w, _positive, "a spacing > 0")
    _need(meta, "n", w, _optional(_int(1)), "an integer >= 1")
    _need(meta, "neighbours_mean", w, _finite, "a number")
    summary = _need(meta, "summary", w, lambda v: isinstance(v, dict), "a table")
    for key, check, what in SUMMARY_KEYS:
        _need(summary, key, f"{w}.summary", check, what)
    _need(summary, "outputs", f"{w}.summary", lambda v: isinstance(v, list) and len(v) == len(times)
          and all(isinstance(e, dict) for e in v), f"a list of {len(times)} tables (one per output time)")  # fmt: skip
    if "path" in summary:
        _need(summary, "path", f"{w}.summary", lambda v: isinstance(v, str), "a string")
    reports = summary.get("boundary")
    if not (reports is None or (isinstance(reports, list) and all(isinstance(r, dict) for r in reports))):
        raise _Bad(f"{w}.summary.boundary is not a list of tables")
    if summary.get("steady") is not None and not isinstance(summary["steady"], dict):
        raise _Bad(f"{w}.summary.steady is not a table")
    boundary = _need(meta, "boundary", w, _optional(lambda v: isinstance(v, dict)), "a table or null")
    if boundary is not None:
        for key in ("names", "types"):
            _need(boundary, key, f"{w}.boundary", lambda v: isinstance(v, list) and all(isinstance(s, str) for s in v),
                  "a list of strings")  # fmt: skip
        if "materials" in boundary:
            _need(boundary, "materials", f"{w}.boundary", lambda v: isinstance(v, list), "a list")
    return meta


def check_matches(state: dict, case, *, force: bool, directory):
    """A clear error when the checkpoint is of another case or code version, unless ``force``; one that
    cannot be forced when its output times are not the case's (or the step it stopped at lies past them).
    A surface case whose file changed since the checkpoint is named as such."""
    problems = []
    if state["case_hash"] != fingerprint(case):
        surface = state.get("surface")
        domain = case.domain
        read = domain.source_file
        if isinstance(surface, dict) and read is not None and surface.get("digest") != read["digest"]:
            problems.append(
                f"another surface file: {domain.path or domain.file} changed since the checkpoint "
                f"(SHA-256 {str(surface.get('digest'))[:12]}... then, {domain.digest[:12]}... now)"
            )
        else:
            problems.append(f"another case (checkpoint: {state['case_name']!r}, hash {state['case_hash']})")
    if state["version"] != __version__:
        problems.append(f"another code version (checkpoint: {state['version']}, this code: {__version__})")
    if problems and not force:
        raise CaseError(
            "--restart",
            f"the checkpoint in {str(directory)!r} is of {' and of '.join(problems)}; "
            "give the same case and options, or --force to continue anyway",
        )
    outputs = tuple(case.outputs)
    times = list(state["times"])
    same = len(times) <= len(outputs) and all(abs(a - b) <= 1e-12 * max(abs(a), abs(b)) for a, b in zip(times, outputs))
    if not same or state["segment"] > len(outputs):
        raise CaseError(
            "--restart",
            f"the checkpoint in {str(directory)!r} has reached the outputs {times[:4]} (segment {state['segment']}), "
            f"which are not this case's first ones {list(outputs[:4])}: give the case and options it was started with",
        )
