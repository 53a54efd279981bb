"""The tools on top of the solver: the ``cpsph`` command, benchmarks, the spectrum, MPI scaling and the
finite-element yardstick. Nothing below imports them."""
