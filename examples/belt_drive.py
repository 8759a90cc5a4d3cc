"""Example model: a damped two-mass belt drive, its damping given as a damping ratio.

A motor-side mass ``m1`` (kg) driven by the force ``F`` (N) pulls a load ``m2`` (kg) through a belt of
stiffness ``k`` (N/m). The belt's damping is written through its damping ratio ``zeta`` (the form in
which input-shaping tools state it, Klipper's default 0.1): with the reduced mass
``mu = m1 m2 / (m1 + m2)`` the belt's damping coefficient is ``c = 2 zeta sqrt(k mu)``, so the one
flexible mode, the belt's stretch ``d = x2 - x1`` with ``mu d'' + c d' + k d = -mu F / m1``, has natural
frequency ``sqrt(k / mu)`` and damping ratio exactly ``zeta``. ``zeta`` may then be an uncertain
parameter like any other (``--spec-param zeta``, ``compare --param zeta``).

The residual metric is the model's energy, kinetic plus the belt's elastic energy, about the goal:
damping takes energy out of the residual vibration after the move, so a residual at ``tf`` of
``E`` decays as about ``E exp(-2 zeta omega t)`` (see the README, "Damping and the residual").
"""
import sympy as sp

from robust_planner.models.base import A_REF, Joint, Model

x1, x2, v1, v2, F = sp.symbols("x1 x2 v1 v2 F", real=True)
m1, m2, k, zeta = sp.symbols("m1 m2 k zeta", positive=True)
c = 2 * zeta * sp.sqrt(k * m1 * m2 / (m1 + m2))
belt = k * (x2 - x1) + c * (v2 - v1)

MODEL = Model(
    name="belt_drive",
    states=(x1, x2, v1, v2),
    state_units=("m", "m", "m/s", "m/s"),
    inputs=(F,),
    input_units=("N",),
    params=(m1, m2, k, zeta),
    nominal=(0.5, 1.5, 40.0, 0.1),
    param_units=("kg", "kg", "N/m", "1"),
    f=sp.Matrix([v1, v2, (belt + F) / m1, -belt / m2]),
    joints=(Joint("motor", "x1", "v1", actuated=True), Joint("load", "x2", "v2")),
    effort_input="F",
    energy=(m1 * v1**2 + m2 * v2**2) / 2 + k * (x2 - x1) ** 2 / 2,
    rigid_effort=(m1 + m2) * A_REF,
    description="damped two-mass belt drive (damping ratio zeta)",
    limit_expressions={"stretch": x2 - x1},
)
