"""The solvers: explicit and implicit time steps and the steady solve, as records in one registry.

:mod:`.registry` holds one record per solver (``pc``, ``rkc``, ``cn``, ``steady``) with its capability
flags and the name of its builder; it is pure data, read by every layer (case validation sits below the
solvers). The closures that advance or settle a field are built in :mod:`.explicit`, :mod:`.implicit`
and :mod:`.steady`; the matrix-free operator, GMRES and the preconditioner the implicit step and the
steady solve share are in :mod:`.krylov`, the spectral radius and the choice of dt in :mod:`.spectrum`.
This package file imports nothing, so reading the registry loads no solver.
"""
