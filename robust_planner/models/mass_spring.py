"""Nonlinear mass-spring oscillator (paper section III, testbench I).

.. math::  m \\ddot q = -k q - k q^3 + u

States ``x = [q, v]`` (m, m/s), input ``u`` (N), parameters ``m`` (kg) and
``k`` (N/m, the spring force is ``k (q + q^3)``).
"""
import sympy as sp

from .base import A_REF, Q_REF, Joint, Model

q, v, u = sp.symbols("q v u", real=True)
m, k = sp.symbols("m k", positive=True)
spring = k * (q + q**3)

MODEL = Model(
    name="mass_spring",
    states=(q, v),
    state_units=("m", "m/s"),
    inputs=(u,),
    input_units=("N",),
    params=(m, k),
    nominal=(1.0, 1.0),
    param_units=("kg", "N/m"),
    f=sp.Matrix([v, (-spring + u) / m]),
    joints=(Joint("mass", "q", "v", actuated=True),),
    effort_input="u",
    # kinetic + elastic (k(q^2/2 + q^4/4)) minus the work of a constant holding force u
    energy=m * v**2 / 2 + k * (q**2 / 2 + q**4 / 4) - u * q,
    rigid_effort=m * A_REF + k * (Q_REF + Q_REF**3),
    description="mass on a hardening spring, force input (paper section III)",
)
