"""A user-defined model in its own file: the linear oscillator m q'' = -k q + u.

It has a closed-form minimum-effort solution, used as an oracle.
"""
import sympy as sp

from robust_planner.models.base import Joint, Model

q, v, u, m, k = sp.symbols("q v u m k", real=True)

MODEL = Model(
    name="linear_oscillator",
    states=(q, v),
    state_units=("m", "m/s"),
    inputs=(u,),
    input_units=("N",),
    params=(m, k),
    nominal=(1.0, 1.0),
    param_units=("kg", "N/m"),
    f=sp.Matrix([v, (-k * q + u) / m]),
    joints=(Joint("mass", "q", "v", actuated=True),),
    effort_input="u",
    energy=m * v**2 / 2 + k * q**2 / 2 - u * q,
)
