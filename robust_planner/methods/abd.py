"""The almost-block-diagonal LU of the collocation Newton matrix, in C on LAPACK's dense kernels.

The Newton matrix of :mod:`robust_planner.methods.bvp` on ``m`` nodes, unknowns ``x_0 ... x_{m-1}``
(each of shape (n,)), is

.. math::
    A_a x_0 = r_a \\ (n_a \\text{ rows}), \\qquad
    D^0_i x_i + D^1_i x_{i+1} = r_i \\ (i = 0 \\dots m - 2), \\qquad
    B_b x_{m-1} = r_b \\ (n - n_a \\text{ rows}).

Block elimination with partial pivoting inside each block (de Boor and Weiss's SOLVEBLOK): with the
``n_a`` rows ``C_i x_i = c_i`` carried from the block before (``C_0 = A_a``), the panel
``W_i = [C_i; D^0_i]`` (shape (n_a + n, n)) is factored ``P_i W_i = [L_11; L_21] U_i`` (LAPACK
``dgetrf``), ``G_i = L_11^{-1} (P_i [0; D^1_i])_{top}`` (``dtrsm``) and the rows carried on are
``C_{i+1} = (P_i [0; D^1_i])_{bottom} - L_21 G_i`` (``dgemm``); the last block ``[C_{m-1}; B_b]`` is
square. The back substitution is ``x_i = U_i^{-1} (g_i - G_i x_{i+1})``. The pivots are chosen among the
same rows as the band LU's (rows of later blocks are zero in block ``i``'s columns), so it is as stable,
with about 30 % fewer flops (``3.3 n^3`` per node against ``4.5 n^3`` for the band, ``n_a = n / 2``)
and those in dense level-3 kernels: about 3 times faster than ``dgbtrf`` on the 8-state chain's 1 515
nodes (n = 32: 33-40 ms against 103 ms), 2 times on 6 plant copies' 619 (n = 56: 40-57 ms against 103 ms).

The C is built once and kept in the derived-code cache (:func:`robust_planner.dynamics.kernel.library`);
LAPACK and BLAS are scipy's, found through ``scipy.linalg.cython_lapack`` and ``cython_blas``. Without a
compiler, or with ``ROBUST_PLANNER_KERNELS=python``, :func:`factor` returns None and the solver keeps
the band LU (the same solution to rounding).
"""
from __future__ import annotations

import ctypes
import hashlib
import threading
from typing import Callable, Literal

import numpy as np

from ..dynamics import kernel

__all__ = ["factor", "available", "SOURCE"]

SOURCE = r"""
/* The almost-block-diagonal LU of robust_planner.methods.abd: see that module for the maths. */
#include <stdlib.h>
#include <string.h>
#include <math.h>

typedef void (*getrf_t)(int *, int *, double *, int *, int *, int *);
typedef void (*getrs_t)(char *, int *, int *, double *, int *, int *, double *, int *, int *);
typedef void (*trsm_t)(char *, char *, char *, char *, int *, int *, double *, double *, int *, double *, int *);
typedef void (*gemm_t)(char *, char *, int *, int *, int *, double *, double *, int *, double *, int *, double *,
                       double *, int *);

typedef int (*threads_t)(int);

static getrf_t getrf;
static getrs_t getrs;
static trsm_t trsm;
static gemm_t gemm;
static threads_t threads; /* OpenBLAS's openblas_set_num_threads_local, or NULL */

void abd_init(void *f_getrf, void *f_getrs, void *f_trsm, void *f_gemm, void *f_threads) {
    getrf = (getrf_t)f_getrf; getrs = (getrs_t)f_getrs; trsm = (trsm_t)f_trsm; gemm = (gemm_t)f_gemm;
    threads = (threads_t)f_threads;
}

static int factor_blocks(int n, int na, long m, const double *d0, const double *d1, const double *bca,
                         const double *bcb, double *W, double *G, int *piv, double *last, int *lastpiv);

/* the blocks are too small for OpenBLAS's threads (their start-up costs more than they save): this thread's
   calls run on one, and the thread count is restored after */
int abd_factor(int n, int na, long m, const double *d0, const double *d1, const double *bca, const double *bcb,
               double *W, double *G, int *piv, double *last, int *lastpiv) {
    int before = threads ? threads(1) : 0;
    int rc = factor_blocks(n, na, m, d0, d1, bca, bcb, W, G, piv, last, lastpiv);
    if (threads) threads(before);
    return rc;
}

/* Factor. d0, d1: (m - 1) blocks n x n, row-major; bca: rows 0..na-1 of an n x n row-major matrix, bcb: rows
   na..n-1 of one. Out: W (m - 1) blocks (na + n) x n column-major (the panels' L and U), G (m - 1) blocks n x n
   column-major, piv (m - 1) x n, last n x n column-major and its pivots. Returns 0, or 1 when singular or not
   finite. */
static int factor_blocks(int n, int na, long m, const double *d0, const double *d1, const double *bca,
                         const double *bcb, double *W, double *G, int *piv, double *last, int *lastpiv) {
    int rows = na + n, info = 0, nn = n, nna = na;
    double one = 1.0, minus = -1.0;
    double *V = malloc(sizeof(double) * (size_t)rows * (size_t)n);
    double *carry = malloc(sizeof(double) * (size_t)(na > 0 ? na : 1) * (size_t)n);
    if (!V || !carry) { free(V); free(carry); return 2; }
    for (int r = 0; r < na; r++)
        for (int c = 0; c < n; c++) carry[r + c * na] = bca[r * n + c];
    for (long i = 0; i < m - 1; i++) {
        double *Wi = W + (size_t)i * rows * n, *Gi = G + (size_t)i * n * n;
        const double *a = d0 + (size_t)i * n * n, *b = d1 + (size_t)i * n * n;
        int *pi = piv + (size_t)i * n;
        for (int c = 0; c < n; c++) {
            for (int r = 0; r < na; r++) { Wi[r + c * rows] = carry[r + c * na]; V[r + c * rows] = 0.0; }
            for (int r = 0; r < n; r++) { Wi[na + r + c * rows] = a[r * n + c]; V[na + r + c * rows] = b[r * n + c]; }
        }
        for (long e = 0; e < (long)rows * n; e++)
            if (!isfinite(Wi[e]) || !isfinite(V[e])) { free(V); free(carry); return 1; }
        getrf(&rows, &nn, Wi, &rows, pi, &info);
        if (info != 0) { free(V); free(carry); return 1; }
        for (int k = 0; k < n; k++) {
            int p = pi[k] - 1;
            if (p != k)
                for (int c = 0; c < n; c++) { double t = V[k + c * rows]; V[k + c * rows] = V[p + c * rows]; V[p + c * rows] = t; }
        }
        trsm("L", "L", "N", "U", &nn, &nn, &one, Wi, &rows, V, &rows);
        for (int c = 0; c < n; c++) memcpy(Gi + (size_t)c * n, V + (size_t)c * rows, sizeof(double) * (size_t)n);
        if (na > 0) {
            gemm("N", "N", &nna, &nn, &nn, &minus, Wi + n, &rows, Gi, &nn, &one, V + n, &rows);
            for (int c = 0; c < n; c++) memcpy(carry + (size_t)c * na, V + n + (size_t)c * rows, sizeof(double) * (size_t)na);
        }
    }
    for (int c = 0; c < n; c++) {
        for (int r = 0; r < na; r++) last[r + c * n] = carry[r + c * na];
        for (int r = na; r < n; r++) last[r + c * n] = bcb[r * n + c];
    }
    free(V); free(carry);
    for (long e = 0; e < (long)n * n; e++) if (!isfinite(last[e])) return 1;
    getrf(&nn, &nn, last, &nn, lastpiv, &info);
    return info != 0;
}

/* Solve with the factors: rhs (n m) in the equations' order [bc_a (na); interval 0 (n); ...; bc_b (n - na)],
   x (n m) node by node. */
void abd_solve(int n, int na, long m, const double *W, const double *G, const int *piv, const double *last,
               const int *lastpiv, const double *rhs, double *x) {
    int rows = na + n, nn = n, one_col = 1, info = 0;
    double b[rows > 0 ? rows : 1], c[na > 0 ? na : 1];
    memcpy(c, rhs, sizeof(double) * (size_t)na);
    for (long i = 0; i < m - 1; i++) {
        const double *Wi = W + (size_t)i * rows * n;
        const int *pi = piv + (size_t)i * n;
        memcpy(b, c, sizeof(double) * (size_t)na);
        memcpy(b + na, rhs + na + (size_t)i * n, sizeof(double) * (size_t)n);
        for (int k = 0; k < n; k++) { int p = pi[k] - 1; if (p != k) { double t = b[k]; b[k] = b[p]; b[p] = t; } }
        for (int k = 0; k < n; k++) {           /* L11 g = b_top, L21 g subtracted from b_bottom */
            double g = b[k];
            const double *col = Wi + (size_t)k * rows;
            for (int r = k + 1; r < rows; r++) b[r] -= col[r] * g;
        }
        memcpy(x + (size_t)i * n, b, sizeof(double) * (size_t)n);
        memcpy(c, b + n, sizeof(double) * (size_t)na);
    }
    double *xl = x + (size_t)(m - 1) * n;
    memcpy(xl, c, sizeof(double) * (size_t)na);
    memcpy(xl + na, rhs + na + (size_t)(m - 1) * n, sizeof(double) * (size_t)(n - na));
    getrs("N", &nn, &one_col, (double *)last, &nn, (int *)lastpiv, xl, &nn, &info);
    for (long i = m - 2; i >= 0; i--) {
        const double *Wi = W + (size_t)i * rows * n, *Gi = G + (size_t)i * n * n, *next = x + (size_t)(i + 1) * n;
        double *xi = x + (size_t)i * n;
        for (int c2 = 0; c2 < n; c2++) {        /* g - G x_{i+1} */
            double v = next[c2];
            const double *col = Gi + (size_t)c2 * n;
            for (int r = 0; r < n; r++) xi[r] -= col[r] * v;
        }
        for (int k = n - 1; k >= 0; k--) {      /* U x_i = ... */
            const double *col = Wi + (size_t)k * rows;
            xi[k] /= col[k];
            double v = xi[k];
            for (int r = 0; r < k; r++) xi[r] -= col[r] * v;
        }
    }
}
"""
"""The C of the factorisation (``abd_factor``) and the solve (``abd_solve``)."""

_lib: list[ctypes.CDLL | None] = []
_lock = threading.Lock()


def _capsule(module: object, name: str) -> int:
    """The address of a function of scipy's cython_lapack / cython_blas."""
    capsule = module.__pyx_capi__[name]  # type: ignore[attr-defined]
    get_name = ctypes.pythonapi.PyCapsule_GetName
    get_name.restype, get_name.argtypes = ctypes.c_char_p, [ctypes.py_object]
    get_pointer = ctypes.pythonapi.PyCapsule_GetPointer
    get_pointer.restype, get_pointer.argtypes = ctypes.c_void_p, [ctypes.py_object, ctypes.c_char_p]
    return int(get_pointer(capsule, get_name(capsule)))


def _threads(lapack: str) -> int | None:
    """The address of OpenBLAS's ``openblas_set_num_threads_local`` (thread-local, OpenBLAS >= 0.3.27) behind
    scipy's LAPACK, or None (another LAPACK, or an older OpenBLAS: the factorisation then runs as it is set)."""
    try:
        return ctypes.cast(ctypes.CDLL(lapack).openblas_set_num_threads_local, ctypes.c_void_p).value
    except (OSError, AttributeError):
        return None


def _library() -> ctypes.CDLL | None:
    with _lock:
        if not _lib:
            _lib.append(_build())
        return _lib[0]


def _build() -> ctypes.CDLL | None:
    if not kernel.enabled():
        return None
    digest = hashlib.sha256(f"robust_planner.abd/{kernel.KERNEL_VERSION}\0{SOURCE}".encode()).hexdigest()
    lib = kernel.library(SOURCE, digest, optimisation="-O2")
    if lib is None:
        return None
    try:
        from scipy.linalg import cython_blas, cython_lapack

        pointers = [_capsule(cython_lapack, "dgetrf"), _capsule(cython_lapack, "dgetrs"),
                    _capsule(cython_blas, "dtrsm"), _capsule(cython_blas, "dgemm")]
        lib.abd_init.restype = None
        lib.abd_init.argtypes = [ctypes.c_void_p] * 5
        lib.abd_init(*pointers, _threads(cython_lapack.__file__))
        lib.abd_factor.restype = ctypes.c_int
        lib.abd_factor.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_long] + [ctypes.c_void_p] * 9
        lib.abd_solve.restype = None
        lib.abd_solve.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_long] + [ctypes.c_void_p] * 7
    except (AttributeError, KeyError, ImportError, ValueError):
        return None
    return lib


def available() -> bool:
    """Whether the compiled factorisation can be had (else the band LU is used)."""
    return _library() is not None


def factor(n_a: int, d0: np.ndarray, d1: np.ndarray, bc_a: np.ndarray,
           bc_b: np.ndarray) -> Callable[[np.ndarray], np.ndarray] | Literal[False] | None:
    """The LU of the Newton matrix as a solve function ``rhs (n m,) -> x (n m,)`` (rhs in the equations'
    order ``[r_a; r_0 ... r_{m-2}; r_b]``, x node by node); False when the matrix is singular or not finite;
    None when the library cannot be had.

    ``d0``, ``d1``: the interval blocks, shape (m - 1, n, n); ``bc_a``, ``bc_b``: the boundary
    Jacobians, shape (n, n), of which rows ``:n_a`` of ``bc_a`` and ``n_a:`` of ``bc_b`` count.
    """
    lib = _library()
    if lib is None:
        return None
    d0, d1, bc_a, bc_b = (np.ascontiguousarray(a, dtype=float) for a in (d0, d1, bc_a, bc_b))
    m = d0.shape[0] + 1
    n = d0.shape[1]
    if d0.shape != (m - 1, n, n) or d1.shape != d0.shape or bc_a.shape != (n, n) or bc_b.shape != (n, n) \
            or not 0 <= n_a <= n:
        raise ValueError(f"blocks (m - 1, n, n), boundary Jacobians (n, n) and 0 <= n_a <= n expected, got "
                         f"{d0.shape}, {d1.shape}, {bc_a.shape}, {bc_b.shape} and n_a = {n_a}")
    w = np.empty((m - 1, n, n_a + n))
    g = np.empty((m - 1, n, n))
    piv = np.empty((m - 1, n), dtype=np.intc)
    last = np.empty((n, n))
    last_piv = np.empty(n, dtype=np.intc)
    rc = lib.abd_factor(n, n_a, m, d0.ctypes.data, d1.ctypes.data, bc_a.ctypes.data, bc_b.ctypes.data,
                        w.ctypes.data, g.ctypes.data, piv.ctypes.data, last.ctypes.data, last_piv.ctypes.data)
    if rc == 2:
        raise MemoryError("no memory for the Newton matrix's factorisation")
    if rc != 0:
        return False

    def solve_with(rhs: np.ndarray) -> np.ndarray:
        b = np.ascontiguousarray(rhs, dtype=float)
        if b.shape != (n * m,):
            raise ValueError(f"right-hand side of shape ({n * m},) expected, got {b.shape}")
        x = np.empty(n * m)
        lib.abd_solve(n, n_a, m, w.ctypes.data, g.ctypes.data, piv.ctypes.data, last.ctypes.data,
                      last_piv.ctypes.data, b.ctypes.data, x.ctypes.data)
        return x

    return solve_with
