"""Sensitivity augmentation (paper eqs. 12-15, derived symbolically).

For uncertain parameters ``eta = (p_1 .. p_m)`` the sensitivities
``S_j = dx/dp_j`` (shape (n,) each) obey, with the input held fixed,

.. math::  \\dot S_j = \\frac{\\partial f}{\\partial x} S_j + \\frac{\\partial f}{\\partial p_j},
           \\qquad S_j(0) = 0,

(the printed eq. 11 differentiates the wrong quantity; this is the correct
variational equation). The augmented state is

.. math::  z = [x;\\ S_1;\\ \\dots;\\ S_m] \\in \\mathbb R^{N},\\quad N = n (1 + m).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import sympy as sp

from .errors import ModelError
from .models.base import Model

__all__ = ["AugmentedSystem", "augment"]


@dataclass(frozen=True)
class AugmentedSystem:
    """The plant augmented with its first-order parameter sensitivities.

    Attributes
    ----------
    model : Model
    robust : tuple of str, length m
        Names of the uncertain parameters.
    z : tuple of sympy.Symbol, length N = n (1 + m)
        ``x`` followed by ``S_1 .. S_m``; the symbol of ``d x_i / d p_j`` is
        called ``S_<x_i>_<p_j>``.
    z_names : tuple of str, length N
        Readable names: ``q1`` ... then ``d(q1)/d(k)`` ...
    F : sympy.Matrix, shape (N, 1)
        Augmented right-hand side in ``z``, the model inputs and parameters.
    """

    model: Model
    robust: tuple[str, ...]
    z: tuple[sp.Symbol, ...]
    z_names: tuple[str, ...]
    F: sp.Matrix

    @property
    def N(self) -> int:
        return len(self.z)


def augment(model: Model, robust: Sequence[str]) -> AugmentedSystem:
    """Augment ``model`` with the sensitivities to the parameters ``robust``.

    Raises
    ------
    ModelError
        If a name is not a parameter of the model, or is repeated.
    """
    robust = tuple(robust)
    if len(set(robust)) != len(robust):
        raise ModelError(f"robust parameters must be distinct, got {list(robust)}")
    x = sp.Matrix(model.states)
    A = model.f.jacobian(x)
    z = list(model.states)
    names = list(model.state_names)
    blocks = [model.f]
    for pname in robust:
        p = model.param(pname)
        S = sp.Matrix([sp.Symbol(f"S_{s}_{pname}", real=True) for s in model.state_names])
        z.extend(S)
        names.extend(f"d({s})/d({pname})" for s in model.state_names)
        blocks.append(A * S + model.f.diff(p))
    return AugmentedSystem(model, robust, tuple(z), tuple(names), sp.Matrix.vstack(*blocks))
