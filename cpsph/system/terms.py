"""The operator as a sum of terms: ``F(T, t) = sum_k F_k(T, t)`` on a system's rows.

A system (:class:`cpsph.system.semidiscrete.Semidiscrete`) holds an immutable tuple of terms, built once
when the system is assembled. Each term is one piece of the right-hand side of ``T_t = F``:

============================  =====================================================================
term                          what it adds to ``F_i``
============================  =====================================================================
:class:`PairSum`              ``s_i sum_j e_ij (T_j - T_i)``: a one-pass interior (sph, taylor2,
                              taylor4, conservative, convection folded into ``e``), or the blend's
                              compact Laplacian (a term of the two-pass term's blend)
:class:`TwoPass`              ``s_i [D (P G T + N g)]_i + (C T)_i``: the two-pass interior (cpsph,
                              fo-ssph, a tensor k) with its boundary closures on the gradient and
                              the blend's terms
:class:`FluxMap`              ``(Z g)_i``: the flux faces' closure of a one-pass interior (or of the
                              blend's compact Laplacian), ``g`` the patches' normal gradients
:class:`Source`               ``f_i / (rho c)_i``
============================  =====================================================================

and the class-stencil path has its own interior term (:class:`cpsph.system.stencil.system.StencilPasses`).
Boundary closures are objects too (:class:`NormalGradient`: ``g = q_in / k`` per flux patch), held by the
term that takes them: a one-pass scheme's :class:`FluxMap` adds ``Z g`` to the rates, a two-pass scheme's
:class:`TwoPass` adds ``n g`` to the gradient before its divergence pass (its zero-flux projection ``P``
is that closure's homogeneous part).

Every term offers

- ``apply(T, t, out)``: ``out[:n] += F_k(T, t)``, and ``assign(T, t, out)``: ``out[:n] = F_k(T, t)`` (the
  first term of a sum assigns, so a sum costs no zeroing pass);
- ``linearise(about)``: the term's derivative at a field whose values on the flux patches' rows are
  ``about`` (None: the surroundings' temperature), as a linear term applied to a perturbation, or None for
  a term that does not depend on ``T`` (a source);
- ``matrix(about)``: that linearisation as a sparse ``n x N`` matrix (the general path, one process).

So the right-hand side, the homogeneous operator of spectra and implicit steps, Newton's Jacobian and the
steady solves' matrix are all sums over the same terms; nothing is switched and restored.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numba import prange

from ..config import njit
from ..discretise import operators as op
from .boundary import add_source, tensor_matrices
from .flux import add_flux


def unsigned(a: np.ndarray) -> np.ndarray:
    """The same non-negative indices viewed as unsigned (no copy): numba then emits no negative-index
    wraparound in the passes' loops, which kept LLVM from vectorising the gathers (docs/performance.md)."""
    return a.view(np.uint64 if a.itemsize == 8 else np.uint32)


def difference(indptr, indices, weights, n: int, N: int):
    """The sparse matrix of ``v -> sum_j w_ij (v_j - v_i)`` (n rows, N columns)."""
    from scipy import sparse

    W = sparse.csr_matrix((weights, indices, indptr), shape=(n, N))
    return (W - sparse.diags(np.asarray(W.sum(axis=1)).ravel(), 0, shape=(n, N))).tocsr()


class Term:
    """One additive piece of ``F``; subclasses implement :meth:`assign` (and :meth:`matrix` where they can)."""

    n: int  # rows

    def apply(self, T, t, out):
        """out[:n] += this term at (T, t)."""
        buf = self._buffer()
        self.assign(T, t, buf)
        out[: self.n] += buf[: self.n]
        return out

    def assign(self, T, t, out):  # pragma: no cover - abstract
        raise NotImplementedError

    def linearise(self, about=None):
        """The linear term ``v -> (dF_k/dT)(about) v`` (None: constant in T). Linear terms return themselves."""
        return self

    def matrix(self, about=None, N: int | None = None):
        """The linearisation as a sparse (n x N) matrix; None where the term does not depend on T."""
        raise NotImplementedError(f"{type(self).__name__} has no assembled matrix (the general path has)")

    def _buffer(self):
        buf = getattr(self, "_scratch", None)
        if buf is None:
            buf = np.zeros(self.n)
            object.__setattr__(self, "_scratch", buf)
        return buf


@dataclass(frozen=True)
class NormalGradient:
    """``g_p = q_in,p / k_p`` per flux patch (:class:`cpsph.system.flux.FluxTerms`): the flux faces' closure."""

    flux: object

    def __call__(self, T, t):
        return self.flux.gradient(T, t)

    def linearise(self, about=None):
        return LinearNormalGradient(self.flux, about)

    def matrix(self, about, N: int, tensor: bool = False):
        """``S`` (patches x N): ``g = S T`` linearised at ``about`` (a tensor k: ``q_in = S T``, not over k)."""
        from scipy import sparse

        flux = self.flux
        lam = flux.slope(about)
        if not tensor:
            lam = lam / flux.k
        P = len(flux.rows)
        return sparse.csr_matrix((lam, (np.arange(P), flux.rows)), shape=(P, N))


@dataclass(frozen=True)
class LinearNormalGradient(NormalGradient):
    """``g_p = (d q_in / dT)(about) T_p / k_p``: the closure linearised about ``about`` (None: the surroundings)."""

    about: object = None

    def __call__(self, T, t):
        return self.flux.linear_gradient(T, t, self.about)

    def linearise(self, about=None):
        return self

    def matrix(self, about, N: int, tensor: bool = False):
        return NormalGradient.matrix(self, self.about, N, tensor)


@dataclass(frozen=True, eq=False)
class PairSum(Term):
    """``F_i = s_i sum_j e_ij (T_j - T_i)`` (``s`` None: 1): one scalar weight per pair."""

    indptr: np.ndarray
    indices: np.ndarray
    e: np.ndarray
    n: int
    scale: np.ndarray | None = None

    def assign(self, T, t, out):
        op.scalar(unsigned(self.indptr), unsigned(self.indices), self.e, T, out)
        if self.scale is not None:
            out[: self.n] *= self.scale
        return out

    def matrix(self, about=None, N=None):
        from scipy import sparse

        M = difference(self.indptr, self.indices, self.e, self.n, N)
        return M if self.scale is None else sparse.diags(self.scale) @ M


@dataclass(frozen=True, eq=False)
class FluxMap(Term):
    """``F = Z g(T, t)``: a sparse map ``Z`` (n x patches) of the flux patches' normal gradients onto the rows
    (:mod:`cpsph.system.flux`)."""

    Z: object
    closure: NormalGradient
    n: int

    def apply(self, T, t, out):
        out[: self.n] += self.Z @ self.closure(T, t)
        return out

    def assign(self, T, t, out):
        out[: self.n] = self.Z @ self.closure(T, t)
        return out

    def linearise(self, about=None):
        return replace(self, closure=self.closure.linearise(about))

    def matrix(self, about=None, N=None):
        return (self.Z @ self.closure.matrix(about, N)).tocsr()


@dataclass(frozen=True, eq=False)
class Source(Term):
    """``F = f / (rho c)`` on the rows (``source_fn(t)``, or a separable source added in one sweep)."""

    source_fn: object
    n: int

    def apply(self, T, t, out):
        add_source(self.source_fn, out[: self.n], t)
        return out

    def assign(self, T, t, out):
        out[: self.n] = 0.0
        return self.apply(T, t, out)

    def linearise(self, about=None):
        return None

    def matrix(self, about=None, N=None):
        return None


@dataclass(frozen=True, eq=False)
class TwoPass(Term):
    """The two-pass interior with its closures on the gradient, and convection:

    .. math::

        q = P\\,K\\,G T + N g, \\qquad F_i = s_i \\left[ (D q)_i + b_i \\cdot q_i \\right] + (C T)_i,

    with ``G`` the corrected gradient, ``K`` a tensor k (None: scalar), ``P`` the zero-flux projections of
    the boundary rows, ``N g`` the flux patches' normals times their normal gradients (times k for a tensor
    k: the conormal flux ``n . K grad T = q_in``), ``D`` the divergence pass (``w_div``, or the gradient's
    weights) with the material interfaces' diagonal term ``b`` (``div_b``), ``s`` ``kc`` for a scalar k or
    ``1 / (rho c)`` for a tensor k, and ``C`` the convection weights (in the gradient's pass over the pairs).
    With the blend, ``F_i = kc_i [(1 - sigma) (D q)_i + sigma (B T)_i] + (C T)_i``: ``B`` the sum of
    ``blend_terms`` (the compact Laplacian, :class:`PairSum`, and its flux map, :class:`FluxMap`), evaluated
    inside the scaling by kc as the blend is defined (docs/method.md section 5). On an MPI rank ``exchange`` fills the halo's q between the passes.
    """

    indptr: np.ndarray
    indices: np.ndarray
    w: np.ndarray
    n: int
    kc: np.ndarray
    q: np.ndarray  # (N, 3) scratch for the gradient
    w_div: np.ndarray | None = None
    div_b: np.ndarray | None = None
    c: np.ndarray | None = None
    s: np.ndarray | None = None  # (n,) scratch for convection
    K: np.ndarray | None = None
    rho_c: np.ndarray | None = None
    neumann_idx: np.ndarray | None = None
    neumann_P: np.ndarray | None = None
    closure: NormalGradient | None = None
    blend: float = 0.0  # sigma: the interior weighs (1 - sigma), the blend's terms sigma
    blend_terms: tuple = ()  # the blend's compact Laplacian and its flux map, inside the scaling by kc
    exchange: object = None

    def assign(self, T, t, out):
        n, q = self.n, self.q
        ip, ix = unsigned(self.indptr), unsigned(self.indices)
        if self.c is None:
            op.gradient(ip, ix, self.w, T, q)
        else:
            op.gradient_and_scalar(ip, ix, self.w, self.c, T, q, self.s)
        if self.K is not None:  # q <- F = K q, on which the boundary conditions act
            conduct(self.K, q)
        if self.neumann_idx is not None and len(self.neumann_idx):
            op.project(self.neumann_idx, self.neumann_P, q)
        if self.closure is not None:
            flux = self.closure.flux
            g = self.closure(T, t)
            if self.K is not None:  # n . F = q_in (g = q_in / k, with k the flux terms' tr K / 3)
                g = g * flux.k
            add_flux(flux.rows, flux.closure_normal, g, q.T)
        if self.exchange is not None:
            self.exchange(q)
        op.divergence(ip, ix, self.w if self.w_div is None else self.w_div, q, out)
        rows = out[:n]
        if self.div_b is not None:
            rows += np.einsum("ia,ia->i", self.div_b, q[:n])
        if self.K is not None:
            rows /= self.rho_c
        else:
            if self.blend:
                rows *= 1.0 - self.blend
                rows += self.blend * evaluate(self.blend_terms, T, t, self._blend_buffer())[:n]
            rows *= self.kc
        if self.c is not None:
            rows += self.s
        return out

    def _blend_buffer(self):
        buf = getattr(self, "_lc", None)
        if buf is None:
            buf = np.zeros(self.n)
            object.__setattr__(self, "_lc", buf)
        return buf

    def linearise(self, about=None):
        if self.closure is None:
            return self
        return replace(self, closure=self.closure.linearise(about), blend_terms=linearised(self.blend_terms, about))

    def matrix(self, about=None, N=None):
        """``s (D (P K G + N Lambda S)) + C`` from the stored weights, block by block (``G_a``, ``D_a`` the
        gradient and divergence blocks, ``(K G)_a = sum_b diag(K_ab) G_b``, ``S`` the closure's matrix)."""
        from scipy import sparse

        n = self.n
        ip, ix = self.indptr, self.indices
        G = [difference(ip, ix, np.ascontiguousarray(self.w[:, a]), n, N) for a in range(3)]
        P = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
        if self.neumann_idx is not None:
            P[self.neumann_idx] = self.neumann_P
        F = G
        if self.K is not None:
            K = tensor_matrices(self.K)
            F = [sum(sparse.diags(K[:, a, b]) @ G[b] for b in range(3)) for a in range(3)]
        Q = [sum(sparse.diags(P[:, a, b]) @ F[b] for b in range(3)) for a in range(3)]
        if self.closure is not None:
            flux = self.closure.flux
            S = self.closure.matrix(about, N, tensor=self.K is not None)
            P_ = len(flux.rows)
            for a in range(3):
                Na = sparse.csr_matrix((flux.closure_normal[:, a], (flux.rows, np.arange(P_))), shape=(n, P_))
                Q[a] = Q[a] + Na @ S
        if self.w_div is None:
            D = sum(G[a] @ Q[a] for a in range(3))  # the divergence blocks are the gradient blocks
        else:
            Dv = [
                difference(ip, ix, np.ascontiguousarray(self.w_div[:, a]), n, N)
                + sparse.diags(self.div_b[:, a], 0, shape=(n, N))
                for a in range(3)
            ]
            D = sum(Dv[a] @ Q[a] for a in range(3))
        if self.K is not None:
            M = sparse.diags(1.0 / self.rho_c) @ D
        else:
            if self.blend:
                D = (1.0 - self.blend) * D + self.blend * assembled(self.blend_terms, about, N)
            M = sparse.diags(self.kc) @ D
        if self.c is not None:
            M = M + difference(ip, ix, self.c, n, N)
        return M.tocsr()


@njit(parallel=True)
def conduct(K, q):
    """q_i <- K_i q_i on the rows (``K`` as (n_rows, 6): xx, yy, zz, xy, xz, yz): the flux ``F = K grad T``."""
    for i in prange(K.shape[0]):
        a, b, c = q[i, 0], q[i, 1], q[i, 2]
        q[i, 0] = K[i, 0] * a + K[i, 3] * b + K[i, 4] * c
        q[i, 1] = K[i, 3] * a + K[i, 1] * b + K[i, 5] * c
        q[i, 2] = K[i, 4] * a + K[i, 5] * b + K[i, 2] * c


def linearised(terms, about=None) -> tuple:
    """The linear terms of ``terms`` at ``about`` (the sources dropped)."""
    out = []
    for term in terms:
        lin = term.linearise(about)
        if lin is not None:
            out.append(lin)
    return tuple(out)


def evaluate(terms, T, t, out):
    """out[:n] <- the sum of ``terms`` at (T, t): the first assigns, the rest add."""
    first, *rest = terms
    first.assign(T, t, out)
    for term in rest:
        term.apply(T, t, out)
    return out


def assembled(terms, about, N: int):
    """The sum of the terms' matrices linearised at ``about`` (n x N, sparse)."""
    total = None
    for term in terms:
        M = term.matrix(about, N)
        if M is not None:
            total = M if total is None else total + M
    return total.tocsr()
