"""The core stays light: importing cpsph (and running a case) loads no optional dependency."""

import subprocess
import sys


def test_import_loads_no_optional_dependency():
    code = (
        "import sys, cpsph; cpsph.run(cpsph.load_case('dirichlet-constant', n=5, t_end=1e-3, dt='auto')); "
        "bad = [m for m in ('pyvista', 'vtk', 'meshio', 'mpi4py', 'matplotlib', 'skfem', 'pyamg') if m in sys.modules]; "
        "assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)
