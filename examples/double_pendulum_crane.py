"""Example model: a gantry crane with a hook and a payload on two ropes (a double pendulum on a cart).

The cart (mass ``M``, position ``x``) is driven by the force ``F``. The hook (mass ``m1``) hangs from it
on a rope of length ``L1`` at angle ``theta1`` from the vertical; the payload (mass ``m2``) hangs from
the hook on a second rope of length ``L2`` at angle ``theta2``. With ``q = (x, theta1, theta2)``, the
equations of motion follow from the Lagrangian ``T - V`` (derived below, symbolically):

.. math::
    T = \\tfrac12 M \\dot x^2 + \\tfrac12 m_1 |\\dot p_1|^2 + \\tfrac12 m_2 |\\dot p_2|^2, \\qquad
    V = m_1 g L_1 (1 - \\cos\\theta_1) + m_2 g (L_1 (1 - \\cos\\theta_1) + L_2 (1 - \\cos\\theta_2)),

``p_1 = (x + L_1 \\sin\\theta_1, -L_1 \\cos\\theta_1)``, ``p_2 = p_1 + (L_2 \\sin\\theta_2, -L_2 \\cos\\theta_2)``;
``M(q) \\ddot q + h(q, \\dot q) = (F, 0, 0)``, solved for ``\\ddot q`` in closed form. The linearisation has two pendulum modes (hook and payload
swinging in and out of phase): a shaper must cancel both. The usual uncertain parameter is the lower
rope's length ``L2`` (a payload slung at an unknown height). The residual metric is ``T + V``.
"""
import sympy as sp

from robust_planner.models.base import A_REF, Joint, Model

x, th1, th2, v, w1, w2, F = sp.symbols("x theta1 theta2 v omega1 omega2 F", real=True)
M, m1, m2, L1, L2, g = sp.symbols("M m1 m2 L1 L2 g", positive=True)

D = th1 - th2
# The Lagrangian's M(q) ddq + h(q, dq) = (F, 0, 0) solved for ddq by hand (Cramer's rule, then
# sin^2 + cos^2 = 1): compact expressions keep the robust derivation short. A test checks them against
# the Lagrangian derived symbolically (test/unit/models/test_example_models.py).
den = M * m1 + M * m2 * sp.sin(D) ** 2 + m1 * (m1 + m2) * sp.sin(th1) ** 2
xdd = (F * (m1 + m2 * sp.sin(D) ** 2) + L1 * m1 * (m1 + m2) * w1**2 * sp.sin(th1)
       + L2 * m1 * m2 * w2**2 * (sp.sin(th2) + sp.sin(2 * th1 - th2)) / 2
       + g * m1 * (m1 + m2) * sp.sin(2 * th1) / 2) / den
th1dd = (F * (m2 * sp.cos(th1 - 2 * th2) - (2 * m1 + m2) * sp.cos(th1))
         - L1 * w1**2 * (M * m2 * sp.sin(2 * D) + m1 * (m1 + m2) * sp.sin(2 * th1))
         - L2 * m2 * w2**2 * ((2 * M + m1) * sp.sin(D) + m1 * sp.sin(th1 + th2))
         - g * ((2 * M * m1 + M * m2 + 2 * m1 * (m1 + m2)) * sp.sin(th1) + M * m2 * sp.sin(th1 - 2 * th2))) / (2 * L1 * den)
th2dd = (F * (m1 + m2) * (sp.cos(2 * th1 - th2) - sp.cos(th2)) / 2
         + L1 * M * (m1 + m2) * w1**2 * sp.sin(D) + L2 * M * m2 * w2**2 * sp.sin(2 * D) / 2
         + M * g * (m1 + m2) * (sp.sin(2 * th1 - th2) - sp.sin(th2)) / 2) / (L2 * den)
T = (M * v**2 + m1 * ((v + L1 * sp.cos(th1) * w1) ** 2 + (L1 * sp.sin(th1) * w1) ** 2)
     + m2 * ((v + L1 * sp.cos(th1) * w1 + L2 * sp.cos(th2) * w2) ** 2
             + (L1 * sp.sin(th1) * w1 + L2 * sp.sin(th2) * w2) ** 2)) / 2
V = m1 * g * L1 * (1 - sp.cos(th1)) + m2 * g * (L1 * (1 - sp.cos(th1)) + L2 * (1 - sp.cos(th2)))

MODEL = Model(
    name="double_pendulum_crane",
    states=(x, th1, th2, v, w1, w2),
    state_units=("m", "rad", "rad", "m/s", "rad/s", "rad/s"),
    inputs=(F,),
    input_units=("N",),
    params=(M, m1, m2, L1, L2, g),
    nominal=(1.0, 0.2, 0.5, 1.0, 0.5, 9.81),
    param_units=("kg", "kg", "kg", "m", "m", "m/s^2"),
    f=sp.Matrix([v, w1, w2, xdd, th1dd, th2dd]),
    joints=(Joint("cart", "x", "v", actuated=True), Joint("hook", "theta1", "omega1"),
            Joint("payload", "theta2", "omega2")),
    effort_input="F",
    energy=T + V,
    rigid_effort=(M + m1 + m2) * A_REF,
    description="gantry crane with hook and payload: cart force F, ropes L1 and L2",
)
