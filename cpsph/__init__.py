"""cpsph: 3-D transient heat conduction with variable coefficients by corrected parallel SPH.

Jiang, Chen, Ren & Li, Acta Physica Sinica 66, 130201 (2017): first-order corrected kernel gradients, a
two-pass Laplacian, upwind convection for the grad-k term. The public API::

    case = cpsph.load_case("dirichlet-constant", n=21, t_end=0.1)
    result = cpsph.run(case)
    result.summary()
    found = cpsph.preview(case)            # the particles, their patches and regions, before a run

Importing cpsph loads no optional dependency (pyvista, meshio, mpi4py).
"""

from .errors import CaseError
from .problem.case import Case, builtin_names, load_case
from .runner.preview import preview
from .runner.result import Result
from .runner.solver import run
from .version import __version__

__all__ = ["Case", "CaseError", "Result", "__version__", "builtin_names", "load_case", "preview", "run"]
