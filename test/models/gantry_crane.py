"""A user-defined model in its own file: a gantry crane (cart and hanging load).

Cart position ``x`` (m) driven by the force ``F`` (N); the load of mass ``m``
hangs on a rope of length ``L`` (m) at angle ``theta`` (rad) from the vertical:

.. math::
    (M + m) \\ddot x + m L (\\ddot\\theta \\cos\\theta - \\dot\\theta^2 \\sin\\theta) = F, \\qquad
    L \\ddot\\theta + \\ddot x \\cos\\theta + g \\sin\\theta = 0.

Neither a flexible joint nor a mass-spring: the oscillation is a pendulum's,
its frequency set by the rope length ``L`` (the usual uncertain parameter).
"""
import sympy as sp

from robust_planner.models.base import A_REF, Joint, Model

x, th, v, w, F = sp.symbols("x theta v omega F", real=True)
M, m, L, g = sp.symbols("M m L g", positive=True)

_den = M + m * sp.sin(th) ** 2
_xdd = (F + m * L * w**2 * sp.sin(th) + m * g * sp.sin(th) * sp.cos(th)) / _den
_thdd = (-F * sp.cos(th) - m * L * w**2 * sp.sin(th) * sp.cos(th) - (M + m) * g * sp.sin(th)) / (L * _den)

MODEL = Model(
    name="gantry_crane",
    states=(x, th, v, w),
    state_units=("m", "rad", "m/s", "rad/s"),
    inputs=(F,),
    input_units=("N",),
    params=(M, m, L, g),
    nominal=(1.0, 0.5, 1.0, 9.81),
    param_units=("kg", "kg", "m", "m/s^2"),
    f=sp.Matrix([v, w, _xdd, _thdd]),
    joints=(Joint("cart", "x", "v", actuated=True), Joint("rope", "theta", "omega")),
    effort_input="F",
    energy=(M + m) * v**2 / 2 + m * L * v * w * sp.cos(th) + m * L**2 * w**2 / 2 + m * g * L * (1 - sp.cos(th)),
    description="gantry crane: cart force F, load on a rope of length L",
    rigid_effort=(M + m) * A_REF,  # cart and load moved as one body: the command input shapers convolve
)
