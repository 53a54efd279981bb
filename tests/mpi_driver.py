"""Run a case on the ranks of mpiexec and save rank 0's gathered fields: ``mpi_driver.py OUT.npz CASE n steps``."""

import sys

import numpy as np

import cpsph
from cpsph.runner.parallel import world

out, name, n, steps = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
method = sys.argv[5] if len(sys.argv) > 5 else None
case = cpsph.load_case(name, n=n, dt="auto", method=method)
comm = world()
# a fixed number of steps: the serial auto dt, times steps, as t_end
probe = cpsph.load_case(name, n=n, dt="auto", t_end=1e-9, method=method)
dt = cpsph.run(probe).dt  # serial estimate on every rank: the same dt everywhere
case = case.replace(dt=dt, t_end=steps * dt, outputs=(steps * dt,))
result = cpsph.run(case, comm=comm)
if comm.rank == 0:
    flows = np.array([e["flow"] for e in result.reports[-1]["regions"]])
    np.savez(out, T=result.fields[-1], x=result.x, e2=np.array([e["e2"] or 0.0 for e in result.errors]), flows=flows)
