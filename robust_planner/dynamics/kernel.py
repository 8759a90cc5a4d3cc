"""Compiled kernels: the generated functions and the validation integrator in C, built with gcc.

The canonical system's functions (:mod:`robust_planner.dynamics.pmp`: ``rhs``, ``jac``, ``control``, ...)
are Python source written by :mod:`robust_planner.dynamics.codegen`: straight-line assignments, common
subexpressions eliminated, evaluated with numpy on a whole mesh at once. At the mesh sizes of a plan
(50 to 1 000 nodes) each numpy operation costs about a microsecond of overhead whatever its size, so the
functions cost 0.1 ms a call; and the validation integrator (DOP853 on the nominal model) calls them at
one point at a time, a few thousand times a plan. This module translates that same source, line by line,
to C (:func:`translate`: the arithmetic, ``**`` and numpy's elementary functions; nothing else is
accepted), and writes

* for each function ``X``, ``pt_X`` (one point) and ``rp_X`` (a loop over a mesh of ``M`` points, every
  argument either of shape ``(len, M)`` or ``(len,)``, shared by all points), called through
  :class:`CompiledFunction` with the numpy function's signature and output shapes;
* the nominal model's ``F`` (``pt_model_f``) and the input ``u(t) = u*(y(t / tf))``, ``y`` the
  collocation spline's cubic pieces by Horner's rule, as
  :func:`robust_planner.methods.collocation.validate` evaluates it;
* scipy's DOP853 step by step: the same Butcher tableau (passed in from scipy at run time), the same
  initial step, error norm (3rd and 5th order estimates) and step-size control (safety 0.9, factors 0.2
  to 10), for the validation and for the free motion of :func:`robust_planner.dynamics.boundary` analysis.

The compiled and the Python paths evaluate the same expressions in the same order, so they agree to
rounding (``test_kernel``). The library is keyed by the SHA-256 of its C source and
:data:`KERNEL_VERSION` and kept beside the derived code (:func:`robust_planner.dynamics.derived_cache.cache_dir`,
the same ownership checks), so a second process compiles nothing. Without gcc, when the build fails, or
with ``ROBUST_PLANNER_KERNELS=python`` in the environment, :func:`build` returns None and the system keeps
its numpy functions (the pure-Python path, the same results).
"""
from __future__ import annotations

import ast
import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np
from scipy.integrate._ivp.rk import DOP853

from . import derived_cache
from ..util import timing

__all__ = ["Kernel", "CompiledFunction", "build", "compiled", "translate", "enabled", "KERNEL_VERSION", "ENV",
           "Untranslatable"]

KERNEL_VERSION = 5
"""The version of the C this module writes: raise it with every change to the template or the translator."""
ENV = "ROBUST_PLANNER_KERNELS"
"""``python`` turns the compiled kernels off (the pure-Python path, the same results)."""

_TABLEAU = np.ascontiguousarray(np.concatenate([DOP853.A[:12, :12].ravel(), DOP853.B, DOP853.C[:12],
                                                DOP853.E3, DOP853.E5]), dtype=float)
"""DOP853's tableau as scipy's solver uses it: A (12 x 12), B (12), C (12), E3 (13), E5 (13)."""

_DOUBLE_P = ctypes.POINTER(ctypes.c_double)
_LONG = ctypes.c_long

_TEMPLATE = r"""
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define MAX_STEPS 2000000L /* a bound, so that a stiff model fails in seconds instead of hanging in C */

typedef void (*rhs_t)(const void *ctx, double t, const double *x, double *dx);

static double rms_scaled(const double *v, const double *scale, int n) {
    double s = 0.0;
    for (int i = 0; i < n; i++) { double q = v[i] / scale[i]; s += q * q; }
    return sqrt(s) / sqrt((double)n);
}

/* scipy.integrate._ivp.common.select_initial_step with order 7 (DOP853's error estimator) */
static double initial_step(rhs_t f, const void *ctx, double t0, const double *y0, const double *f0,
                           double interval, int n, double rtol, double atol, double *work) {
    double *scale = work, *y1 = work + n, *f1 = work + 2 * n, *d = work + 3 * n;
    if (interval == 0.0) return 0.0;
    for (int i = 0; i < n; i++) scale[i] = atol + fabs(y0[i]) * rtol;
    double d0 = rms_scaled(y0, scale, n), d1 = rms_scaled(f0, scale, n);
    double h0 = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
    h0 = fmin(h0, interval);
    for (int i = 0; i < n; i++) y1[i] = y0[i] + h0 * f0[i];
    f(ctx, t0 + h0, y1, f1);
    for (int i = 0; i < n; i++) d[i] = f1[i] - f0[i];
    double d2 = rms_scaled(d, scale, n) / h0;
    double h1 = (d1 <= 1e-15 && d2 <= 1e-15) ? fmax(1e-6, h0 * 1e-3) : pow(0.01 / fmax(d1, d2), 1.0 / 8.0);
    return fmin(fmin(100 * h0, h1), interval);
}

/* scipy's DOP853 (RungeKutta._step_impl, rk_step, DOP853._estimate_error_norm) from t0 to t1 > t0 */
static int dop853(rhs_t f, const void *ctx, int n, double t0, double t1, double *y, double rtol, double atol,
                  const double *tab) {
    const double *A = tab, *B = tab + 144, *C = tab + 156, *E3 = tab + 168, *E5 = tab + 181;
    double *K = malloc(sizeof(double) * (size_t)n * 20);
    if (!K) return -2;
    double *ynew = K + 13 * n, *ytmp = K + 14 * n, *fcur = K + 15 * n, *work = K + 16 * n;
    f(ctx, t0, y, fcur);
    double h_abs = initial_step(f, ctx, t0, y, fcur, t1 - t0, n, rtol, atol, work), t = t0;
    long steps = 0;
    while (t < t1) {
        if (++steps > MAX_STEPS) { free(K); return -4; }
        double min_step = 10 * fabs(nextafter(t, INFINITY) - t), h = 0, t_new = t;
        if (h_abs < min_step) h_abs = min_step;
        int accepted = 0, rejected = 0;
        while (!accepted) {
            if (h_abs < min_step) { free(K); return -1; }
            t_new = t + h_abs;
            if (t_new - t1 > 0) t_new = t1;
            h = t_new - t;
            h_abs = fabs(h);
            memcpy(K, fcur, sizeof(double) * (size_t)n);
            for (int s = 1; s < 12; s++) {
                for (int i = 0; i < n; i++) {
                    double acc = 0.0;
                    for (int j = 0; j < s; j++) acc += K[j * n + i] * A[s * 12 + j];
                    ytmp[i] = y[i] + acc * h;
                }
                f(ctx, t + C[s] * h, ytmp, K + s * n);
            }
            for (int i = 0; i < n; i++) {
                double acc = 0.0;
                for (int j = 0; j < 12; j++) acc += K[j * n + i] * B[j];
                ynew[i] = y[i] + h * acc;
            }
            f(ctx, t + h, ynew, K + 12 * n);
            double n5 = 0.0, n3 = 0.0;
            for (int i = 0; i < n; i++) {
                double scale = atol + fmax(fabs(y[i]), fabs(ynew[i])) * rtol, e5 = 0.0, e3 = 0.0;
                for (int j = 0; j < 13; j++) { e5 += K[j * n + i] * E5[j]; e3 += K[j * n + i] * E3[j]; }
                e5 /= scale; e3 /= scale;
                n5 += e5 * e5; n3 += e3 * e3;
            }
            double err = (n5 == 0.0 && n3 == 0.0) ? 0.0 : fabs(h) * n5 / sqrt((n5 + 0.01 * n3) * n);
            if (!isfinite(err)) { free(K); return -3; }
            if (err < 1) {
                double factor = err == 0.0 ? 10.0 : fmin(10.0, 0.9 * pow(err, -1.0 / 8.0));
                if (rejected) factor = fmin(1.0, factor);
                h_abs *= factor;
                accepted = 1;
            } else {
                h_abs *= fmax(0.2, 0.9 * pow(err, -1.0 / 8.0));
                rejected = 1;
            }
        }
        t = t_new;
        memcpy(y, ynew, sizeof(double) * (size_t)n);
        memcpy(fcur, K + 12 * n, sizeof(double) * (size_t)n);
    }
    free(K);
    return 0;
}

typedef struct {
    const double *coef, *knots, *p, *c;
    int pieces, ny;
    double tf, lo, hi;
    double y[NY], u[NU];
} spline_ctx;

/* s->u = u*(y(t / tf)), y by Horner on the spline's piece (bisect_right on the knots), t clipped to [lo, hi] */
static void spline_input(spline_ctx *s, double t) {
    double tau = fmin(fmax(t, s->lo), s->hi) / s->tf;
    int lo = 0, hi = s->pieces + 1;
    while (lo < hi) { int mid = (lo + hi) / 2; if (tau < s->knots[mid]) hi = mid; else lo = mid + 1; }
    int i = lo - 1;
    if (i < 0) i = 0;
    if (i > s->pieces - 1) i = s->pieces - 1;
    double d = tau - s->knots[i];
    size_t stride = (size_t)s->pieces * (size_t)s->ny;
    for (int j = 0; j < s->ny; j++) {
        const double *cj = s->coef + (size_t)i * s->ny + j;
        double v = cj[0];
        for (int k = 1; k < 4; k++) v = v * d + cj[k * stride];
        s->y[j] = v;
    }
    pt_control(s->y, s->p, s->c, s->u);
}

static void spline_rhs(const void *vctx, double t, const double *x, double *dx) {
    spline_ctx *s = (spline_ctx *)vctx;
    spline_input(s, t);
    pt_model_f(x, s->u, s->p, dx);
}

/* the input at the n times t (clipped to [0, tf]), u of shape (n, NU) */
void rp_inputs(const double *p, const double *c, const double *coef, const double *knots, int pieces, double tf,
               const double *t, long n, double *u) {
    spline_ctx s = {coef, knots, p, c, pieces, NY, tf, 0.0, tf};
    for (long k = 0; k < n; k++) {
        spline_input(&s, t[k]);
        memcpy(u + k * NU, s.u, sizeof(double) * NU);
    }
}

int rp_validate(const double *x0, const double *p, const double *c, const double *coef, const double *knots,
                int pieces, double tf, double rtol, double atol, const double *tab, double *x_end) {
    spline_ctx s = {coef, knots, p, c, pieces, NY, tf, 0.0, tf};
    memcpy(x_end, x0, sizeof(double) * NX);
    return dop853(spline_rhs, &s, NX, 0.0, tf, x_end, rtol, atol, tab);
}

typedef struct { const double *p; double u[NU]; } free_ctx;

static void free_rhs(const void *vctx, double t, const double *z, double *dz) {
    free_ctx *s = (free_ctx *)vctx;
    (void)t;
    pt_F(z, s->u, s->p, dz);
}

int rp_free_motion(const double *z0, const double *p, double tf, double rtol, double atol, const double *tab,
                   double *z_end) {
    free_ctx s = {p};
    memset(s.u, 0, sizeof s.u);
    memcpy(z_end, z0, sizeof(double) * NZ);
    return dop853(free_rhs, &s, NZ, 0.0, tf, z_end, rtol, atol, tab);
}
"""


class Untranslatable(ValueError):
    """Generated source with a construct the C translator does not know (the system keeps numpy)."""


_CALLS = {"sqrt": "sqrt", "sin": "sin", "cos": "cos", "tan": "tan", "exp": "exp", "log": "log",
          "arcsin": "asin", "arccos": "acos", "arctan": "atan", "arctan2": "atan2", "sinh": "sinh",
          "cosh": "cosh", "tanh": "tanh", "abs": "fabs", "absolute": "fabs", "hypot": "hypot",
          "power": "pow", "log1p": "log1p", "expm1": "expm1", "cbrt": "cbrt"}
"""numpy functions of the generated source and their C99 names."""
_OPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/"}


@dataclass(frozen=True)
class Translated:
    """One generated function in C: its point function's source, the length of each argument (the symbols it
    reads, possibly none) and the output shape."""

    name: str
    source: str
    lengths: tuple[int, ...]
    rows: int
    cols: int
    flat: bool


def translate(name: str, source: str) -> Translated:
    """The C point function ``pt_<name>(a0, a1, ..., out)`` of a :func:`~robust_planner.dynamics.codegen.vectorize`
    source: ``out[i * cols + j]`` is entry ``(i, j)``; raises :class:`Untranslatable` on anything else."""
    tree = ast.parse(source)
    fn = tree.body[0]
    if len(tree.body) != 1 or not isinstance(fn, ast.FunctionDef):
        raise Untranslatable(f"{name}: one function definition expected")
    args = [a.arg for a in fn.args.args]
    lengths = [0] * len(args)
    body: list[str] = []
    shape: tuple[int, ...] = ()
    for stmt in fn.body:
        if isinstance(stmt, ast.Return):
            continue
        if not (isinstance(stmt, ast.Assign) and len(stmt.targets) == 1):
            raise Untranslatable(f"{name}: line {stmt.lineno} is not a single assignment")
        target, value = stmt.targets[0], stmt.value
        if isinstance(target, ast.Name) and target.id in ("_shape", "_out"):
            shape = _zeros_shape(value) if target.id == "_out" else shape
            continue
        if isinstance(target, ast.Name):
            arg = _argument(value, args)
            if arg is not None:
                lengths[arg[0]] = max(lengths[arg[0]], arg[1] + 1)
            body.append(f"    const double v_{target.id} = {_expr(value, args)};")
        elif isinstance(target, ast.Subscript) and isinstance(target.value, ast.Name) and target.value.id == "_out":
            index = _index(target.slice)
            cols = shape[1] if len(shape) > 1 else 1
            flat_index = index[0] * cols + (index[1] if len(index) > 1 else 0)
            body.append(f"    out[{flat_index}] = {_expr(value, args)};")
        else:
            raise Untranslatable(f"{name}: line {stmt.lineno} assigns to something else than a name or _out")
    if not shape:
        raise Untranslatable(f"{name}: no output array")
    params = ", ".join(f"const double *{a}" for a in args)
    unused = [f"    (void){a};" for a in args]
    size = shape[0] * (shape[1] if len(shape) > 1 else 1)
    zero = [f"    memset(out, 0, sizeof(double) * {size});"]  # the entries that are zero are not assigned
    text = "\n".join([f"static void pt_{name}({params}, double *out) {{"] + unused + zero + body + ["}"])
    return Translated(name, text, tuple(lengths), shape[0],
                      shape[1] if len(shape) > 1 else 1, len(shape) == 1)


def _zeros_shape(value: ast.expr) -> tuple[int, ...]:
    """``(r,)`` or ``(r, c)`` of ``numpy.zeros((r, c) + _shape)``."""
    if (isinstance(value, ast.Call) and isinstance(value.args[0], ast.BinOp)
            and isinstance(value.args[0].left, ast.Tuple)):
        dims = [d.value for d in value.args[0].left.elts if isinstance(d, ast.Constant)]
        if dims and all(isinstance(d, int) for d in dims):
            return tuple(d for d in dims if isinstance(d, int))
    raise Untranslatable("the output array is not numpy.zeros((rows[, cols]) + _shape)")


def _index(node: ast.expr) -> tuple[int, ...]:
    elts = node.elts if isinstance(node, ast.Tuple) else [node]
    if not all(isinstance(e, ast.Constant) and isinstance(e.value, int) for e in elts):
        raise Untranslatable("an output index that is not a constant")
    return tuple(int(e.value) for e in elts)  # type: ignore[attr-defined]


def _argument(node: ast.expr, args: list[str]) -> tuple[int, int] | None:
    """``(argument, index)`` of ``_aG[i]``, else None."""
    if (isinstance(node, ast.Subscript) and isinstance(node.value, ast.Name) and node.value.id in args
            and isinstance(node.slice, ast.Constant) and isinstance(node.slice.value, int)):
        return args.index(node.value.id), int(node.slice.value)
    return None


def _expr(node: ast.expr, args: list[str]) -> str:
    """C for one expression of the generated source (constants as doubles, so ``1/2`` stays 0.5)."""
    arg = _argument(node, args)
    if arg is not None:
        return f"{args[arg[0]]}[{arg[1]}]"
    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and not isinstance(node.value, bool):
        value = float(node.value)
        if not np.isfinite(value):
            raise Untranslatable(f"the constant {node.value!r}")
        return repr(value)
    if isinstance(node, ast.Name):
        return f"v_{node.id}"
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        return f"({'-' if isinstance(node.op, ast.USub) else '+'}{_expr(node.operand, args)})"
    if isinstance(node, ast.BinOp) and type(node.op) in _OPS:
        return f"({_expr(node.left, args)} {_OPS[type(node.op)]} {_expr(node.right, args)})"
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow):
        return _power(node, args)
    if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and isinstance(node.func.value, ast.Name)
            and node.func.value.id == "numpy" and node.func.attr in _CALLS and not node.keywords):
        return f"{_CALLS[node.func.attr]}({', '.join(_expr(a, args) for a in node.args)})"
    if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "numpy"
            and node.attr in ("pi", "e")):
        return repr(float(getattr(np, node.attr)))
    raise Untranslatable(f"the expression {ast.unparse(node)!r}")


def _power(node: ast.BinOp, args: list[str]) -> str:
    """``x ** y``: numpy's exact fast paths for the exponents 2 and -1, else ``pow``."""
    base = _expr(node.left, args)
    exponent = node.right
    if (isinstance(exponent, ast.UnaryOp) and isinstance(exponent.op, ast.USub)
            and isinstance(exponent.operand, ast.Constant) and isinstance(exponent.operand.value, (int, float))):
        value = -float(exponent.operand.value)
    elif isinstance(exponent, ast.Constant) and isinstance(exponent.value, (int, float)):
        value = float(exponent.value)
    else:
        return f"pow({base}, {_expr(exponent, args)})"
    if value == 2.0:
        return f"({base} * {base})"
    if value == -1.0:
        return f"(1.0 / {base})"
    return f"pow({base}, {value!r})"


def _mesh_loop(t: Translated) -> str:
    """``rp_<name>(M, a0, s0, t0, a1, s1, t1, ..., out)``: element ``i`` of argument ``g`` at point ``k`` is
    ``a_g[i * s_g + k * t_g]``; entry ``e`` of the output at point ``k`` is ``out[e * M + k]``."""
    n = len(t.lengths)
    params = ", ".join(f"const double *a{g}, long s{g}, long t{g}" for g in range(n))
    size = t.rows * t.cols
    lines = [f"void rp_{t.name}(long M, {params}, double *out) {{"]
    lines += [f"    double b{g}[{max(t.lengths[g], 1)}];" for g in range(n)]
    lines += [f"    double o[{size}];", "    for (long k = 0; k < M; k++) {"]
    lines += [f"        for (int i = 0; i < {t.lengths[g]}; i++) b{g}[i] = a{g}[i * s{g} + k * t{g}];" for g in range(n)]
    lines += [f"        pt_{t.name}({', '.join(f'b{g}' for g in range(n))}, o);",
              f"        for (int e = 0; e < {size}; e++) out[e * M + k] = o[e];", "    }", "}"]
    return "\n".join(lines)


def c_source(sources: Mapping[str, str], model_f: str) -> tuple[str, dict[str, Translated]]:
    """The library's C source from a system's generated sources (name -> Python source) and the nominal
    model's ``F`` (for the validation, the free motion and the inputs); with the translation of each function."""
    translated = {name: translate(name, src) for name, src in sources.items()}
    nominal = translated["model_f"] = translate("model_f", model_f)
    system_f, control = translated["F"], translated["control"]
    parts = ["#include <math.h>", "#include <stdlib.h>", "#include <string.h>",
             f"#define NX {nominal.lengths[0]}", f"#define NZ {system_f.lengths[0]}",
             f"#define NY {control.lengths[0]}", f"#define NU {system_f.lengths[1]}"]
    parts += [t.source for t in translated.values()]
    # the loops and the integrator optimised at any level (the point functions above take the library's)
    parts.append('#pragma GCC optimize ("O1")')
    parts += [_mesh_loop(t) for t in translated.values()]
    parts.append(_blocks(translated["jac"]))
    return "\n\n".join(parts) + _TEMPLATE, translated


def _blocks(jac: Translated) -> str:
    """``rp_blocks(M, y, y_middle, p, c, tf, h, d0, d1)``: the Newton matrix's blocks of every interval ``i``
    (row-major ``n x n``, :func:`robust_planner.methods.bvp.newton_blocks` has the formulas) from the Jacobian
    ``tf * jac(y, p, c)`` at the nodes ``y`` (shape (n, M)) and midpoints ``y_middle`` (shape (n, M - 1)); the
    product ``J_mid J`` skips the zero entries of ``J_mid``."""
    n = jac.rows
    if len(jac.lengths) != 3 or jac.cols != n or jac.lengths[0] != n:
        raise Untranslatable("jac(y, p, c) of shape (n, n) expected")
    return f"""int rp_blocks(long M, const double *y, const double *ym, const double *p, const double *c, double tf,
               const double *h, double *d0, double *d1) {{
    double b[{n}], *j0 = malloc(sizeof(double) * {5 * n * n});
    if (!j0) return -2;
    double *j1 = j0 + {n * n}, *jm = j1 + {n * n}, *p0 = jm + {n * n}, *p1 = p0 + {n * n};
    for (int i = 0; i < {n}; i++) b[i] = y[i * M];
    pt_jac(b, p, c, j1);
    for (long k = 0; k + 1 < M; k++) {{
        memcpy(j0, j1, sizeof(double) * {n * n});
        for (int i = 0; i < {n}; i++) b[i] = y[i * M + k + 1];
        pt_jac(b, p, c, j1);
        for (int i = 0; i < {n}; i++) b[i] = ym[i * (M - 1) + k];
        pt_jac(b, p, c, jm);
        if (k == 0) for (int e = 0; e < {n * n}; e++) j0[e] *= tf;
        for (int e = 0; e < {n * n}; e++) {{ j1[e] *= tf; jm[e] *= tf; p0[e] = 0.0; p1[e] = 0.0; }}
        for (int r = 0; r < {n}; r++)
            for (int q = 0; q < {n}; q++) {{
                double a = jm[r * {n} + q];
                if (a == 0.0) continue;
                for (int e = 0; e < {n}; e++) {{ p0[r * {n} + e] += a * j0[q * {n} + e]; p1[r * {n} + e] += a * j1[q * {n} + e]; }}
            }}
        double hk = h[k], h6 = hk / 6, h12 = hk * hk / 12;
        double *o0 = d0 + k * {n * n}, *o1 = d1 + k * {n * n};
        for (int r = 0; r < {n}; r++)
            for (int e = 0; e < {n}; e++) {{
                int x = r * {n} + e;
                double eye = r == e ? 1.0 : 0.0;
                o0[x] = -eye - h6 * (j0[x] + 2 * jm[x]) - h12 * p0[x];
                o1[x] = eye - h6 * (j1[x] + 2 * jm[x]) + h12 * p1[x];
            }}
    }}
    free(j0);
    return 0;
}}"""


POINT_LINES = 120
"""Below this many lines of source a function is called in numpy at a single point: a few microseconds of
scalar arithmetic there, against about ten of marshalling the call into C."""


class CompiledFunction:
    """A generated function in C with the numpy function's signature: ``fun(*args)`` returns shape
    ``(rows,) + M`` (or ``(rows, cols) + M``) for a first argument of shape ``(len, *M)``, ``M`` one mesh
    axis or none; a small function at a single point (:data:`POINT_LINES`) and other shapes go to the numpy
    function, which gives the same values."""

    def __init__(self, cfun: Any, t: Translated, python: Callable[..., np.ndarray]) -> None:
        self._cfun, self._t, self.python = cfun, t, python
        self.source = getattr(python, "source", "")
        self.__doc__ = python.__doc__
        self._point_in_numpy = self.source.count("\n") < POINT_LINES

    def __call__(self, *args: Any) -> np.ndarray:
        t = self._t
        first = np.asarray(args[0], dtype=float)
        if (len(args) != len(t.lengths) or first.ndim not in (1, 2) or first.shape[0] != t.lengths[0]
                or (first.ndim == 1 and self._point_in_numpy)):
            return self.python(*args)
        m = first.shape[1] if first.ndim == 2 else 1
        call: list[Any] = [m]
        keep = []
        for a, length in zip(args, t.lengths):
            arr = np.ascontiguousarray(a, dtype=float)
            if arr.ndim == 1 and arr.shape[0] >= length:
                call += [arr.ctypes.data, 1, 0]
            elif arr.ndim == 2 and first.ndim == 2 and arr.shape == (length, m):
                call += [arr.ctypes.data, m, 1]
            else:
                return self.python(*args)
            keep.append(arr)
        out = np.empty((t.rows * t.cols, m))
        self._cfun(*call, out.ctypes.data)
        shape = (t.rows,) if t.flat else (t.rows, t.cols)
        return out.reshape(shape + ((m,) if first.ndim == 2 else ()))


@dataclass(frozen=True)
class Kernel:
    """The compiled library of one derived system: its functions, the validation and the free motion."""

    lib: ctypes.CDLL
    translated: Mapping[str, Translated]
    nx: int
    nz: int
    ny: int
    nu: int

    def function(self, name: str, python: Callable[..., np.ndarray]) -> CompiledFunction:
        """The compiled ``name`` (``python``: the numpy function, for the shapes the C loop does not take)."""
        cfun = getattr(self.lib, f"rp_{name}")
        t = self.translated[name]
        cfun.restype = None
        cfun.argtypes = [_LONG] + [ctypes.c_void_p, _LONG, _LONG] * len(t.lengths) + [ctypes.c_void_p]
        return CompiledFunction(cfun, t, python)

    def blocks(self, y: np.ndarray, y_middle: np.ndarray, p: np.ndarray, c: np.ndarray, tf: float,
               h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The collocation Newton matrix's blocks ``(d0, d1)``, each of shape (m - 1, n, n), of the system
        ``dy/dtau = tf F(y)`` on the mesh steps ``h`` (shape (m - 1,)), from the nodes ``y`` (shape (n, m)) and
        the midpoints ``y_middle`` (shape (n, m - 1)); the formulas are
        :func:`robust_planner.methods.bvp.newton_blocks`'."""
        yc, ym = (np.ascontiguousarray(a, dtype=float) for a in (y, y_middle))
        n, m = yc.shape
        if n != self.translated["jac"].rows or ym.shape != (n, m - 1) or np.shape(h) != (m - 1,):
            raise ValueError(f"nodes ({self.translated['jac'].rows}, m), midpoints (n, m - 1) and steps (m - 1,) "
                             f"expected, got {yc.shape}, {ym.shape} and {np.shape(h)}")
        keep = [np.ascontiguousarray(a, dtype=float) for a in (p, c, h)]
        d0, d1 = np.empty((m - 1, n, n)), np.empty((m - 1, n, n))
        rc = self.lib.rp_blocks(m, yc.ctypes.data, ym.ctypes.data, keep[0].ctypes.data, keep[1].ctypes.data,
                                float(tf), keep[2].ctypes.data, d0.ctypes.data, d1.ctypes.data)
        if rc != 0:
            raise MemoryError("no memory for the Newton matrix's blocks")
        return d0, d1

    def validate(self, x0: np.ndarray, p: np.ndarray, c: np.ndarray, spline: tuple[np.ndarray, np.ndarray],
                 tf: float, tols: tuple[float, float]) -> np.ndarray:
        """``x(tf)`` of the nominal model driven by ``u*(y(t / tf))`` from ``x0`` (shape (nx,)): ``spline`` =
        ``(coef, knots)`` of the PPoly ``y``, shapes (4, pieces, ny) and (pieces + 1,); ``tols`` =
        ``(rtol, atol)``. Raises RuntimeError when the integration fails."""
        coef, knots = self._spline(spline)
        out = np.empty(self.nx)
        arrays = [np.ascontiguousarray(a, dtype=float) for a in (x0, p, c)] + [coef, knots]
        rc = self.lib.rp_validate(*[a.ctypes.data_as(_DOUBLE_P) for a in arrays], coef.shape[1], float(tf),
                                  *map(float, tols), _TABLEAU.ctypes.data_as(_DOUBLE_P), out.ctypes.data_as(_DOUBLE_P))
        return _checked(rc, out)

    def inputs(self, p: np.ndarray, c: np.ndarray, spline: tuple[np.ndarray, np.ndarray], tf: float,
               t: np.ndarray) -> np.ndarray:
        """``u*(y(t / tf))`` at the times ``t`` (shape (n,), clipped to [0, tf]), shape (n, n_u)."""
        coef, knots = self._spline(spline)
        times = np.ascontiguousarray(t, dtype=float).ravel()
        out = np.empty((times.size, self.nu))
        arrays = [np.ascontiguousarray(a, dtype=float) for a in (p, c)] + [coef, knots]
        self.lib.rp_inputs(*[a.ctypes.data_as(_DOUBLE_P) for a in arrays], coef.shape[1], float(tf),
                           times.ctypes.data_as(_DOUBLE_P), times.size, out.ctypes.data_as(_DOUBLE_P))
        return out

    def spline_of(self, sol: Any) -> tuple[np.ndarray, np.ndarray] | None:
        """``(coef, knots)`` of a plan's collocation solution when it is a spline of this system (a PPoly of
        shape (4, pieces, ny)), else None (then the caller evaluates it in Python)."""
        coef, knots = getattr(sol, "c", None), getattr(sol, "x", None)
        if (isinstance(coef, np.ndarray) and isinstance(knots, np.ndarray) and coef.ndim == 3
                and coef.shape[2] == self.ny):
            return coef, knots
        return None

    def _spline(self, spline: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        coef, knots = (np.ascontiguousarray(a, dtype=float) for a in spline)
        if coef.ndim != 3 or coef.shape[0] != 4 or coef.shape[2] != self.ny or knots.size != coef.shape[1] + 1:
            raise ValueError(f"spline of shape (4, pieces, {self.ny}) on pieces + 1 knots expected, got "
                             f"{coef.shape} on {knots.size}")
        return coef, knots

    def free_motion(self, z0: np.ndarray, p: np.ndarray, tf: float, tols: tuple[float, float]) -> np.ndarray:
        """``z(tf)`` of the augmented system with zero input from ``z0`` (shape (nz,))."""
        out = np.empty(self.nz)
        arrays = [np.ascontiguousarray(a, dtype=float) for a in (z0, p)]
        rc = self.lib.rp_free_motion(*[a.ctypes.data_as(_DOUBLE_P) for a in arrays], float(tf), *map(float, tols),
                                     _TABLEAU.ctypes.data_as(_DOUBLE_P), out.ctypes.data_as(_DOUBLE_P))
        return _checked(rc, out)


def _checked(rc: int, out: np.ndarray) -> np.ndarray:
    if rc != 0:
        reason = {-1: "required step size is less than spacing between numbers", -2: "out of memory",
                  -3: "the state left the domain (non-finite)",
                  -4: "more than 2 000 000 steps (a stiff model: the explicit integrator cannot follow it)"}.get(rc, f"code {rc}")
        raise RuntimeError(f"integration failed: {reason}")
    return out


def enabled() -> bool:
    """Whether compiled kernels are on (:data:`ENV` is not ``python``)."""
    return os.environ.get(ENV, "").strip().lower() != "python"


_loaded: dict[str, Kernel | None] = {}
_lock = threading.Lock()


def build(sources: Mapping[str, str], model_f: str) -> Kernel | None:
    """The kernel of a system (its generated sources, name -> Python source, and the nominal model's ``F``),
    from the cache or built; None when kernels are off, the source has a construct the translator does not
    know, or gcc is missing or fails."""
    if not enabled():
        return None
    try:
        text, translated = c_source(sources, model_f)
    except (Untranslatable, SyntaxError, KeyError, IndexError):
        return None
    optimisation = optimisation_of(text)
    digest = hashlib.sha256(f"robust_planner.kernel/{KERNEL_VERSION}\0{optimisation}\0{text}".encode()).hexdigest()
    with _lock:
        if digest not in _loaded:
            _loaded[digest] = _load_or_build(text, translated, digest, optimisation)
        return _loaded[digest]


LARGE_SOURCE = 100_000
"""(characters) Above this a library's generated point functions are built at -O0: gcc's register allocation
at -O1 grows fast with their straight-line length (the XY crane's 240 kB: 5.6 s at -O1, 0.8 s at -O0, for a warm
plan 15 % slower; the double-pendulum crane's 150 kB: 2.8 s against 0.6 s). The loops and the integrator stay
at -O1 (``#pragma GCC optimize``)."""


def optimisation_of(text: str) -> str:
    """gcc's optimisation level for the library of the C source ``text`` (:data:`LARGE_SOURCE`)."""
    return "-O0" if len(text) > LARGE_SOURCE else "-O1"


_alone: dict[str, CompiledFunction | None] = {}


def compiled(python: Callable[..., np.ndarray]) -> Callable[..., np.ndarray]:
    """A function of :mod:`robust_planner.dynamics.codegen` built alone in C (its point function and mesh loop,
    kept in the derived-code cache like a kernel): what a simulation calls 10^5 times, one column per plant,
    where numpy's overhead per call is 100-150 us against a few in C. ``python`` itself when kernels are off,
    its source does not translate or gcc fails; the same values either way."""
    if not enabled():
        return python
    source = str(getattr(python, "source", ""))
    name = source[4:source.find("(")] if source.startswith("def ") else ""
    if not name.isidentifier():
        return python
    with _lock:
        if source not in _alone:
            _alone[source] = _build_alone(name, source, python)
        fun = _alone[source]
    return python if fun is None else fun


def _build_alone(name: str, source: str, python: Callable[..., np.ndarray]) -> CompiledFunction | None:
    try:
        t = translate(name, source)
    except (Untranslatable, SyntaxError, KeyError, IndexError):
        return None
    text = "\n\n".join(["#include <math.h>", t.source, '#pragma GCC optimize ("O1")', _mesh_loop(t)])
    optimisation = optimisation_of(text)
    digest = hashlib.sha256(f"robust_planner.kernel.alone/{KERNEL_VERSION}\0{optimisation}\0{text}".encode()
                            ).hexdigest()
    with timing.phase("compilation"):
        lib = library(text, digest, optimisation)
    if lib is None:
        return None
    try:
        cfun = getattr(lib, f"rp_{name}")
    except AttributeError:
        return None
    cfun.restype = None
    cfun.argtypes = [_LONG] + [ctypes.c_void_p, _LONG, _LONG] * len(t.lengths) + [ctypes.c_void_p]
    return CompiledFunction(cfun, t, python)


def _load_or_build(text: str, translated: Mapping[str, Translated], digest: str, optimisation: str
                   ) -> Kernel | None:
    lib = library(text, digest, optimisation)
    return None if lib is None else _open(lib, translated)


def library(text: str, digest: str, optimisation: str = "-O1", load: Callable[[Path], Any] | None = None) -> Any:
    """The shared library of the C source ``text``, from the derived-code cache (keyed by ``digest``, ownership
    checked as for the derived code) or built with gcc (``optimisation``: -O1 for the long generated sources,
    where -O2 takes several times as long to build) and stored there; None without gcc or when the build
    fails. ``load(path)`` opens it (None when it cannot): ctypes by default; CasADi's ``external`` for its
    generated functions."""
    opener = _load if load is None else load
    folder = derived_cache.cache_dir()
    path = folder / f"{digest}.so" if folder is not None else None
    if path is not None and derived_cache.trusted(path):
        found = opener(path)
        if found is not None:
            return found
    gcc = shutil.which("gcc")
    if gcc is None:
        return None
    with tempfile.TemporaryDirectory(prefix="robust-planner-kernel-") as tmp:
        src, built = Path(tmp) / "kernel.c", Path(tmp) / "kernel.so"
        src.write_text(text, encoding="utf-8")
        try:
            subprocess.run([gcc, optimisation, "-shared", "-fPIC", "-o", str(built), str(src), "-lm"], check=True,
                           capture_output=True, timeout=600)
        except (OSError, subprocess.SubprocessError):
            return None
        if path is not None and derived_cache.store_file(path, built):
            return opener(path)
        return opener(built)  # loaded before the folder goes: the mapping stays


def _load(path: Path) -> ctypes.CDLL | None:
    try:
        return ctypes.CDLL(str(path))
    except OSError:
        return None


def _open(lib: ctypes.CDLL, translated: Mapping[str, Translated]) -> Kernel | None:
    try:
        lib.rp_validate.restype = lib.rp_free_motion.restype = ctypes.c_int
        lib.rp_validate.argtypes = [_DOUBLE_P] * 5 + [ctypes.c_int] + [ctypes.c_double] * 3 + [_DOUBLE_P] * 2
        lib.rp_free_motion.argtypes = [_DOUBLE_P] * 2 + [ctypes.c_double] * 3 + [_DOUBLE_P] * 2
        lib.rp_inputs.restype = None
        lib.rp_inputs.argtypes = [_DOUBLE_P] * 4 + [ctypes.c_int, ctypes.c_double, _DOUBLE_P, _LONG, _DOUBLE_P]
        lib.rp_blocks.restype = ctypes.c_int
        lib.rp_blocks.argtypes = [_LONG] + [ctypes.c_void_p] * 4 + [ctypes.c_double] + [ctypes.c_void_p] * 3
    except AttributeError:
        return None
    return Kernel(lib, translated, nx=translated["model_f"].lengths[0], nz=translated["F"].lengths[0],
                  ny=translated["control"].lengths[0], nu=translated["F"].lengths[1])
