"""Nonlinear flexible joint, motor torque input (paper section IV, testbench II).

.. math::
    J_1 \\ddot q_1 &= k \\Delta q + k \\Delta q^3 + u \\\\
    J_2 \\ddot q_2 &= -k \\Delta q - k \\Delta q^3, \\qquad \\Delta q = q_2 - q_1

States ``x = [q1, q2, w1, w2]`` (rad, rad/s): motor and link angle and
speed. Input ``u``: motor torque (N m). Parameters ``J1``, ``J2`` (kg m^2) and
``k`` (N m/rad). Residual energy (eqs. 30-32, eq. 32 corrected):
``E = (J1 w1^2 + J2 w2^2)/2 + k (dq^2/2 + dq^4/4)``. Limit expression ``deflection = q2 - q1``
(the spring's deflection, rad).
"""
import sympy as sp

from .base import A_REF, Joint, Model

q1, q2, w1, w2, u = sp.symbols("q1 q2 w1 w2 u", real=True)
J1, J2, k = sp.symbols("J1 J2 k", positive=True)
dq = q2 - q1
spring = k * (dq + dq**3)  # torque the spring exerts on the motor side

MODEL = Model(
    name="flexible_joint",
    states=(q1, q2, w1, w2),
    state_units=("rad", "rad", "rad/s", "rad/s"),
    inputs=(u,),
    input_units=("N m",),
    params=(J1, J2, k),
    nominal=(1.0, 1.0, 1.0),
    param_units=("kg m^2", "kg m^2", "N m/rad"),
    f=sp.Matrix([w1, w2, (spring + u) / J1, -spring / J2]),
    joints=(Joint("motor", "q1", "w1", actuated=True), Joint("link", "q2", "w2")),
    effort_input="u",
    energy=(J1 * w1**2 + J2 * w2**2) / 2 + k * (dq**2 / 2 + dq**4 / 4),
    rigid_effort=(J1 + J2) * A_REF,
    description="two inertias coupled by a hardening torsional spring, motor torque input",
    position_variant="flexible_joint_position",
    limit_expressions={"deflection": dq},
)
