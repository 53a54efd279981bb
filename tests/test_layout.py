"""The shape of the package: the core stays light, the layers have no import cycle, no test hook ships,
no module outgrows one concept, and every environment variable read is in the one table."""

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "cpsph"
# lowest first; a module may import its own layer and the layers below, never one above
LAYERS = [
    {
        "cpsph.config",
        "cpsph.errors",
        "cpsph.schemes",
        "cpsph.solve.registry",
        "cpsph.sums",
        "cpsph.paper",
        "cpsph.version",
    },
    {"cpsph.problem"},
    {"cpsph.discretise"},
    {"cpsph.system"},
    {"cpsph.solve"},  # the solvers; their registry (pure data) sits in the base layer above
    {"cpsph.runner"},
    {"cpsph.fem"},  # the finite-element yardsticks: above the runner (its error norms), below the commands
    {"cpsph.tools", "cpsph.viz", "cpsph.__main__"},
]
UNROLLED = {"sweeps.py"}  # hand-unrolled numba kernels may stay side by side in one file
MAX_LINES = 620


def modules():
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


def imports(name, path):
    """Every cpsph module ``name`` imports (relative and absolute, at any depth of the file)."""
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    known = modules()
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for alias in node.names:
                full = f"{target}.{alias.name}"
                found.add(full if full in known else target)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
    return {t for t in found if t in known and t != name}


def graph():
    mods = modules()
    g = {}
    for name, path in mods.items():
        # a package's __init__ and its own modules are one room: edges between them are not layering
        g[name] = {t for t in imports(name, path) if not t.startswith(name + ".") and not name.startswith(t + ".")}
    return g


def layer_of(name):
    for i, layer in enumerate(LAYERS):
        if any(name == top or name.startswith(top + ".") for top in layer):
            return i
    return None


def test_import_loads_no_optional_dependency():
    code = (
        "import sys, cpsph; cpsph.run(cpsph.load_case('dirichlet-constant', n=5, t_end=1e-3, dt='auto')); "
        "bad = [m for m in ('pyvista', 'vtk', 'meshio', 'mpi4py', 'matplotlib', 'skfem', 'pyamg') if m in sys.modules]; "
        "assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


def test_no_import_cycle():
    g = graph()
    state, cycles = {}, []

    def visit(v, path):
        state[v] = 1
        path.append(v)
        for w in sorted(g[v]):
            if state.get(w) == 1:
                cycles.append(" -> ".join(path[path.index(w) :] + [w]))
            elif w not in state:
                visit(w, path)
        path.pop()
        state[v] = 2

    for v in sorted(g):
        if v not in state:
            visit(v, [])
    assert not cycles, cycles


def test_no_layer_imports_one_above():
    g = graph()
    bad = []
    for name, targets in g.items():
        if name == "cpsph":  # the public API re-exports from the layers
            continue
        mine = layer_of(name)
        assert mine is not None, f"{name} is in no layer: add it to LAYERS"
        bad += [f"{name} -> {t}" for t in targets if t != "cpsph" and layer_of(t) > mine]
    assert not bad, bad


def test_the_detector_sees_a_cycle(tmp_path, monkeypatch):
    """The cycle test is not vacuous: two modules that import each other are reported."""
    pkg = tmp_path / "cpsph"
    (pkg / "a").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "a" / "__init__.py").write_text("")
    (pkg / "a" / "x.py").write_text("from . import y\n")
    (pkg / "a" / "y.py").write_text("def f():\n    from .x import g\n")
    monkeypatch.setattr(sys.modules[__name__], "PACKAGE", pkg)
    with pytest.raises(AssertionError, match="cpsph.a.x -> cpsph.a.y -> cpsph.a.x"):
        test_no_import_cycle()


def test_no_file_over_the_limit():
    big = {
        str(p.relative_to(PACKAGE)): n
        for p in PACKAGE.rglob("*.py")
        if (n := len(p.read_text().splitlines())) > MAX_LINES
    }
    assert all(Path(p).name in UNROLLED for p in big), big


def test_no_test_hook_in_shipped_code():
    hooks = [str(p) for p in PACKAGE.rglob("*.py") if "CPSPH_TEST" in p.read_text()]
    assert not hooks


def test_every_environment_variable_read_is_in_the_table():
    from cpsph.config import ENVIRONMENT

    read = set()
    for p in PACKAGE.rglob("*.py"):
        read |= set(re.findall(r"""["'](CPSPH_[A-Z_]+)["']""", p.read_text()))
    assert read <= set(ENVIRONMENT), read - set(ENVIRONMENT)
