"""Flexible joint behind a position-controlled drive: motor acceleration input.

The drive (or PLC) makes the motor follow the planned angle exactly, so the
input is the motor acceleration ``a`` (rad/s^2) and the link obeys

.. math::  J_2 \\ddot q_2 = -k \\Delta q - k \\Delta q^3, \\qquad \\Delta q = q_2 - q_1.

Minimum effort here means minimum ``\\int a^2 dt``; an effort limit bounds
the motor acceleration. ``J1`` is kept so the motor torque the drive must
supply, ``J1 a - k (dq + dq^3)``, can be reported.
"""
import sympy as sp

from .base import A_REF, Joint, Model

q1, q2, w1, w2, a = sp.symbols("q1 q2 w1 w2 a", real=True)
J1, J2, k = sp.symbols("J1 J2 k", positive=True)
dq = q2 - q1
spring = k * (dq + dq**3)

MODEL = Model(
    name="flexible_joint_position",
    states=(q1, q2, w1, w2),
    state_units=("rad", "rad", "rad/s", "rad/s"),
    inputs=(a,),
    input_units=("rad/s^2",),
    params=(J1, J2, k),
    nominal=(1.0, 1.0, 1.0),
    param_units=("kg m^2", "kg m^2", "N m/rad"),
    f=sp.Matrix([w1, w2, a, -spring / J2]),
    joints=(Joint("motor", "q1", "w1", actuated=True), Joint("link", "q2", "w2")),
    effort_input="a",
    energy=(J1 * w1**2 + J2 * w2**2) / 2 + k * (dq**2 / 2 + dq**4 / 4),
    rigid_effort=A_REF,
    description="flexible joint whose motor angle is imposed by a position drive",
    limit_expressions={"deflection": dq},
)
