"""The discretisation: particles, the kernel, and the weights of the operators on a particle set.

:mod:`.particles` (layouts), :mod:`.kernels` (the quintic spline), :mod:`.operators` (neighbours, volumes,
corrected gradients, convection weights, the CSR passes), :mod:`.taylor` (moment weights) and
:mod:`.compact` (the compact Laplacian of the blend). Depends on :mod:`cpsph.problem` only.
"""
