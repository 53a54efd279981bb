"""A tensor conductivity: ``rho c T_t = div(K grad T) + f`` with ``k`` a diagonal or full symmetric tensor
(docs/materials.md). The two-pass schemes take it in flux form: ``q = G T``, ``F = K q`` (the boundary
conditions act on F), ``T_t = (D F + f) / (rho c)``. Patch tests (a linear field has a constant F), rotated
orthotropic and x-dependent manufactured solutions, the steady operator matrix, and the refusals."""

import math
import subprocess
import sys
import tomllib

import numpy as np
import pytest
import sympy as sp

from cpsph.discretise.particles import make_particles
from cpsph.errors import CaseError
from cpsph.problem.case import dump_summary, fingerprint, from_dict
from cpsph.runner.solver import run
from cpsph.system import make_system
from cpsph.system.general import operator_matrix

X = sp.symbols("x y z", real=True)
t = sp.Symbol("t", real=True)

DIAGONAL = [[3.0, 0, 0], [0, 1.0, 0], [0, 0, 0.5]]
FULL = [[3.0, 0.5, 0.2], [0.5, 2.0, 0.1], [0.2, 0.1, 1.0]]
# grad T of the linear field per tensor, chosen so that (K a)_z = 0: the z faces are zero-flux for it
SLOPES = {"diagonal": (2.0, -1.0, 0.0), "full": (1.0, 1.0, -0.3)}
TENSORS = {"diagonal": DIAGONAL, "full": FULL}


def _k_value(K, shape):
    """``material.k`` as a case file writes it: 3 expressions (diagonal) or 3 lists of 3."""
    if shape == "diagonal":
        return [repr(K[i][i]) for i in range(3)]
    return [[repr(K[i][j]) for j in range(3)] for i in range(3)]


def _linear_doc(shape, faces, n=9, **run):
    """The linear field ``T = 300 + a . x`` with face data consistent with it: Dirichlet values, zero-flux
    where ``n . K a = 0`` (the z faces), the inward flux ``q_in = n . K a`` on flux faces, and a convective
    face with ``T_inf = T + q_in / h``."""
    K, a = TENSORS[shape], np.array(SLOPES[shape])
    Ka = np.array(K) @ a
    assert abs(Ka[2]) < 1e-12
    lin = "300 + {!r}*x + {!r}*y + {!r}*z".format(*map(float, a))
    normals = {"xmin": (0, -1), "xmax": (0, 1), "ymin": (1, -1), "ymax": (1, 1), "zmin": (2, -1), "zmax": (2, 1)}
    boundary = {}
    for face, kind in faces.items():
        axis, sign = normals[face]
        q_in = float(sign * Ka[axis])
        if kind == "dirichlet":
            boundary[face] = {"type": "dirichlet", "T": lin}
        elif kind == "neumann":
            assert abs(q_in) < 1e-12
            boundary[face] = {"type": "neumann"}
        elif kind == "flux":
            boundary[face] = {"type": "flux", "q": repr(q_in)}
        else:
            boundary[face] = {"type": "convection", "h": "3", "T_inf": f"({lin}) + {q_in / 3!r}"}
    doc = {
        "name": "linear",
        "particles": {"n": n},
        "material": {"k": _k_value(K, shape), "rho": "2", "c": "1.5"},
        "initial": {"T": lin},
        "boundary": boundary,
        "exact": {"T": lin},
        "run": {"method": "cpsph", "t_end": 0.01, **run},
    }
    return doc, a


ALL_DIRICHLET = dict.fromkeys(("xmin", "xmax", "ymin", "ymax", "zmin", "zmax"), "dirichlet")
MIXED = {
    "xmin": "dirichlet",
    "xmax": "flux",
    "ymin": "convection",
    "ymax": "flux",
    "zmin": "neumann",
    "zmax": "neumann",
}


def _system(doc):
    case = from_dict(doc)
    p = make_particles(case)
    return case, p, make_system(case, p)


# ---- the schema ------------------------------------------------------------------------------------------


def test_tensor_k_is_parsed_kept_and_fingerprinted():
    doc, _ = _linear_doc("full", ALL_DIRICHLET)
    case = from_dict(doc)
    assert [str(e) for e in case.k_tensor] == ["3.0", "2.0", "1.0", "0.5", "0.2", "0.1"]
    assert math.isclose(float(case.k.sym), 2.0)  # Case.k: the isotropic part tr K / 3
    assert case.default_material.k_tensor == case.k_tensor
    assert dump_summary(case)["k_tensor"] == [["3.0", "0.5", "0.2"], ["0.5", "2.0", "0.1"], ["0.2", "0.1", "1.0"]]
    diagonal = from_dict(_linear_doc("diagonal", ALL_DIRICHLET)[0])
    assert [str(e) for e in diagonal.k_tensor[3:]] == ["0", "0", "0"]
    other = dict(
        doc, material=dict(doc["material"], k=[["3.0", "0.5", "0.2"], ["0.5", "2.0", "0.1"], ["0.2", "0.1", "1.5"]])
    )
    assert fingerprint(from_dict(other)) != fingerprint(case)
    # a scalar k keeps the description (and fingerprint) it had: no k_tensor key
    scalar = dict(doc, material={"k": "2"})
    assert "k_tensor" not in dump_summary(from_dict(scalar))


def test_symmetry_compares_expressions():
    doc, _ = _linear_doc("full", ALL_DIRICHLET)
    doc["material"]["k"] = [["2 + x", "y*x", "0"], ["x*y", "2", "2*(z + 1)/10"], ["0", "0.2*z + 0.2", "1"]]
    assert from_dict(doc).k_tensor[3].sym == sp.Symbol("x", real=True) * sp.Symbol("y", real=True)


# ---- patch tests: a linear field has a constant flux F = K a --------------------------------------------


@pytest.mark.parametrize("method", ["cpsph", "fo-ssph"])
@pytest.mark.parametrize("faces", [ALL_DIRICHLET, MIXED], ids=["dirichlet", "mixed"])
@pytest.mark.parametrize("shape", ["diagonal", "full"])
def test_linear_field_is_a_steady_state(shape, faces, method):
    """F(T) = 0 to round-off: Dirichlet faces, zero-flux faces where n . K a = 0, flux and convective faces
    with q_in = n . K a (the conormal condition n . K grad T = q_in)."""
    doc, a = _linear_doc(shape, faces, method=method)
    case, p, system = _system(doc)
    assert system.path == "general" and system.K is not None
    out = np.zeros(system.N)
    system.rhs(300 + p.x @ a, 0.0, out)
    assert np.abs(out).max() < 1e-9 * 300 / p.d0**2


@pytest.mark.parametrize("shape", ["diagonal", "full"])
def test_steady_solve_reproduces_the_linear_field(shape):
    """The steady solver's sparse LU on operator_matrix: the linear field from a zero start."""
    doc, a = _linear_doc(shape, MIXED, steady=True)
    doc["initial"] = {"T": "0"}
    r = run(from_dict(doc))
    assert r.status == "ok" and r.errors[-1]["max_abs_error"] < 1e-8


def test_operator_matrix_is_the_homogeneous_operator():
    """operator_matrix mirrors rhs term by term for a tensor (varying K, flux and convective faces)."""
    doc, _ = _linear_doc("full", MIXED)
    doc["material"]["k"] = [["3 + x", "0.5*y", "0.2"], ["0.5*y", "2", "0.1*z"], ["0.2", "0.1*z", "1 + x*y"]]
    case, p, system = _system(doc)
    M = operator_matrix(system)
    v = np.random.default_rng(1).standard_normal(system.N)
    v[~system.free] = 0.0
    out = np.zeros(system.N)
    system.homogeneous(v, out)
    Mv = M @ v
    Mv[~system.free] = 0.0
    np.testing.assert_allclose(Mv, out, rtol=1e-11, atol=1e-11 * np.abs(out).max())


def test_isotropic_tensor_is_the_scalar_k():
    """k = [2, 2, 2] gives the operator of k = "2" (the flux form of a constant k is k times the two-pass
    Laplacian), to round-off."""
    doc, a = _linear_doc("diagonal", MIXED)
    doc["material"]["k"] = ["2", "2", "2"]
    doc["boundary"] = {"default": {"type": "dirichlet", "T": "0"}, "xmax": {"type": "flux", "q": "x*y + 1"}}
    _, p, tensor = _system(doc)
    doc["material"]["k"] = "2"
    doc["run"]["path"] = "general"
    _, _, scalar = _system(doc)
    T = np.sin(p.x @ np.array([1.0, 2.0, 0.5]))
    out_t, out_s = np.zeros(tensor.N), np.zeros(scalar.N)
    tensor.rhs(T, 0.0, out_t)
    scalar.rhs(T, 0.0, out_s)
    np.testing.assert_allclose(out_t, out_s, rtol=1e-12, atol=1e-12 * np.abs(out_s).max())


# ---- manufactured solutions -----------------------------------------------------------------------------


def rotation(axis, angle):
    """Rodrigues: the rotation by ``angle`` about ``axis``."""
    u = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    cross = np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
    return math.cos(angle) * np.eye(3) + math.sin(angle) * cross + (1 - math.cos(angle)) * np.outer(u, u)


def manufactured_doc(K, T, n, t_end):
    """A case whose exact solution is ``T``: ``f = rho c T_t - div(K grad T)`` (rho c = 1), Dirichlet faces."""
    grad = [sp.diff(T, v) for v in X]
    flux = [sum(K[i][j] * grad[j] for j in range(3)) for i in range(3)]
    f = sp.diff(T, t) - sum(sp.diff(flux[i], X[i]) for i in range(3))
    return {
        "name": "anisotropic",
        "particles": {"n": n},
        "material": {"k": [[str(K[i][j]) for j in range(3)] for i in range(3)]},
        "source": {"f": str(f)},
        "initial": {"T": str(T.subs(t, 0))},
        "boundary": {"default": {"type": "dirichlet", "T": str(T)}},
        "exact": {"T": str(T)},
        "run": {"method": "cpsph", "t_end": t_end},
    }


SINES = sp.sin(sp.pi * X[0]) * sp.sin(sp.pi * X[1]) * sp.sin(sp.pi * X[2]) * sp.exp(-t)
_R = rotation((1, 2, 3), 0.7)
_K = _R @ np.diag([10.0, 1.0, 0.1]) @ _R.T
ROTATED = [[sp.Float(float(_K[min(i, j), max(i, j)])) for j in range(3)] for i in range(3)]  # symmetric text
x = X[0]
VARYING = [
    [2 + x, sp.cos(x) / 2, sp.Rational(3, 10) + x / 4],
    [sp.cos(x) / 2, 1 + x**2, sp.Rational(1, 5)],
    [sp.Rational(3, 10) + x / 4, sp.Rational(1, 5), sp.Rational(3, 2) - x / 2],
]


def _orders(K, t_end, ns=(9, 13, 17)):
    errors, spacings = [], []
    for n in ns:
        r = run(from_dict(manufactured_doc(K, SINES, n, t_end)))
        assert r.status == "ok" and r.path == "general"
        errors.append(r.errors[-1]["max_abs_error"])
        spacings.append(r.d0)
    return [math.log(errors[i] / errors[i + 1]) / math.log(spacings[i] / spacings[i + 1]) for i in range(len(ns) - 1)]


def test_rotated_orthotropic_converges_at_second_order():
    """K = R diag(10, 1, 0.1) R^T, R a rotation by 0.7 about (1, 2, 3): max error at t = 0.02 (measured
    0.202, 0.087, 0.048 at n = 9, 13, 17: orders 2.07, 2.05). Later (t = 0.1) the two-pass scheme's growing
    boundary mode (docs/method.md section 5, rate ~0.007 lambda_max(K) / (rho c d0^2)) shows in the max error
    from n = 17 on; E2 and the centre error keep second order."""
    assert min(_orders(ROTATED, 0.02)) >= 1.8


def test_varying_tensor_converges_at_second_order():
    """Entries depending on x, off-diagonal ones nonzero on every face: max error at t = 0.1."""
    assert min(_orders(VARYING, 0.1)) >= 1.8


def test_auto_step_is_stable_for_a_stiff_direction():
    """dt = "auto" from the power-iteration radius, which sees lambda_max(K) = 10: the run stays bounded and
    the radius is that of the dense operator (within 2%)."""
    doc = manufactured_doc(ROTATED, SINES, 9, 0.02)
    case, p, system = _system(doc)
    M = operator_matrix(system).toarray()
    free = np.flatnonzero(system.free)
    dense = float(np.abs(np.linalg.eigvals(M[np.ix_(free, free)])).max())
    r = run(case)
    assert r.status == "ok" and 0.98 * dense <= r.spectral_radius <= 1.001 * dense
    assert r.dt <= 2.0 / dense


# ---- refusals -------------------------------------------------------------------------------------------


def _refused(doc, field, *words):
    with pytest.raises(CaseError) as info:
        case = from_dict(doc)
        run(case)
    assert info.value.field == field, str(info.value)
    text = str(info.value)
    assert "\n" not in text and all(w in text for w in words), text
    return text


@pytest.mark.parametrize(
    "k",
    [["1", "2"], [["1", "0", "0"], ["0", "1", "0"]], [["1", "0"], ["0", "1"], ["0", "0"]], ["1", ["2"], "3"], []],
)
def test_wrong_shape_is_refused(k):
    doc, _ = _linear_doc("full", ALL_DIRICHLET)
    doc["material"]["k"] = k
    _refused(doc, "material.k", "list of 3")


def test_asymmetric_tensor_is_refused():
    doc, _ = _linear_doc("full", ALL_DIRICHLET)
    doc["material"]["k"] = [["3", "0.5", "0"], ["0.4", "2", "0"], ["0", "0", "1"]]
    _refused(doc, "material.k", "symmetric", "k[0][1]")


def test_bad_entry_names_its_place():
    doc, _ = _linear_doc("diagonal", ALL_DIRICHLET)
    doc["material"]["k"] = ["3", "1 + t", "1"]
    _refused(doc, "material.k", "[1]")


def test_indefinite_tensor_is_refused_at_set_up():
    doc, _ = _linear_doc("full", ALL_DIRICHLET)
    doc["material"]["k"] = [["1", "0", "0"], ["0", "1", "2*x"], ["0", "2*x", "1"]]  # eigenvalue 1 - 2x
    text = _refused(doc, "material.k", "positive definite", "smallest eigenvalue is", "at (")
    value = float(text.split("eigenvalue is ")[1].split()[0])
    point = [float(v) for v in text.split("at (")[1].rstrip(")").split(",")]
    assert value <= 0 and math.isclose(value, 1 - 2 * point[0], abs_tol=1e-12)


@pytest.mark.parametrize("method", ["taylor2", "taylor4", "sph"])
def test_one_pass_schemes_refuse_a_tensor(method):
    doc, _ = _linear_doc("full", ALL_DIRICHLET, method=method)
    _refused(doc, "material.k", "cpsph", "fo-ssph", method)


def test_blend_refuses_a_tensor():
    doc, _ = _linear_doc("full", ALL_DIRICHLET, sigma=0.03)
    _refused(doc, "run.sigma", "cpsph", "fo-ssph", "sigma = 0")


def test_stencil_path_refuses_a_tensor():
    doc, _ = _linear_doc("full", ALL_DIRICHLET, n=13, path="stencil")
    _refused(doc, "run.path", "general")


def test_material_regions_refuse_a_tensor():
    doc, _ = _linear_doc("full", ALL_DIRICHLET)
    doc["material"]["inner"] = {"box": [[0, 0, 0], [0.5, 1, 1]], "k": "2"}
    _refused(doc, "material.k", "single material")
    doc, _ = _linear_doc("full", ALL_DIRICHLET)
    doc["material"] = {"k": "1", "inner": {"box": [[0, 0, 0], [0.5, 1, 1]], "k": ["1", "2", "3"]}}
    _refused(doc, "material.inner.k", "single material")


def test_isotropic_references_refuse_a_tensor():
    doc, _ = _linear_doc("diagonal", ALL_DIRICHLET)
    doc["exact"] = {"T": "fgm-1d"}
    _refused(doc, "exact.T", "isotropic")


def test_cli_refuses_an_indefinite_tensor(tmp_path):
    text = """
name = "indefinite"
[particles]
n = 7
[material]
k = [["1", "2", "0"], ["2", "1", "0"], ["0", "0", "1"]]
[boundary.default]
type = "dirichlet"
T = "0"
[run]
t_end = 0.01
"""
    tomllib.loads(text)
    path = tmp_path / "indefinite.toml"
    path.write_text(text)
    proc = subprocess.run(
        [sys.executable, "-m", "cpsph", "run", str(path)], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "material.k" in lines[0] and "eigenvalue is -1" in lines[0], proc.stderr
