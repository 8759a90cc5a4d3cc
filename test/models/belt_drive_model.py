"""A user-defined model in its own file: a damped two-mass belt drive.

Motor-side mass ``m1`` driven by the force ``F``; load ``m2`` on a belt of stiffness ``k`` and damping
``c``. The belt's stretch ``x2 - x1`` is declared as a limit expression (a joint limit may bound it).
"""
import sympy as sp

from robust_planner.models.base import A_REF, Joint, Model

x1, x2, v1, v2, F = sp.symbols("x1 x2 v1 v2 F", real=True)
m1, m2, k = sp.symbols("m1 m2 k", positive=True)
c = sp.Symbol("c", nonnegative=True)  # 0: an undamped belt
belt = k * (x2 - x1) + c * (v2 - v1)

MODEL = Model(
    name="belt_drive",
    states=(x1, x2, v1, v2),
    state_units=("m", "m", "m/s", "m/s"),
    inputs=(F,),
    input_units=("N",),
    params=(m1, m2, k, c),
    nominal=(0.5, 1.5, 40.0, 0.2),
    param_units=("kg", "kg", "N/m", "N s/m"),
    f=sp.Matrix([v1, v2, (belt + F) / m1, -belt / m2]),
    joints=(Joint("motor", "x1", "v1", actuated=True), Joint("load", "x2", "v2")),
    effort_input="F",
    energy=(m1 * v1**2 + m2 * v2**2) / 2 + k * (x2 - x1) ** 2 / 2,
    rigid_effort=(m1 + m2) * A_REF,
    description="damped two-mass belt drive",
    limit_expressions={"stretch": x2 - x1},
)
