"""Example model: an XY gantry crane, two driven carts and a load on a rope swinging in two directions.

The trolley (the mass ``Mx`` the force ``Fx`` moves, position ``x``) runs on a bridge; the bridge with the
trolley (the mass ``My`` the force ``Fy`` moves, position ``y``) runs on the rails. The load (mass ``m``)
hangs from the trolley on a rope of length ``L``; its direction is ``n = (sin(theta_x) cos(theta_y),
sin(theta_y), -cos(theta_x) cos(theta_y))`` (``theta_x`` the swing along ``x``, ``theta_y`` across it). With
``q = (x, y, theta_x, theta_y)`` the Lagrangian is

.. math::
    T = \\tfrac12 M_x \\dot x^2 + \\tfrac12 M_y \\dot y^2 + \\tfrac12 m |(\\dot x, \\dot y, 0) + L \\dot n|^2,
    \\qquad V = m g L (1 - \\cos\\theta_x \\cos\\theta_y).

Its equations, solved in closed form (a test checks them against the Euler-Lagrange equations derived
symbolically): the carts feel the rope's pull, ``m tau n_h`` with ``n_h = (n_x, n_y)`` and
``tau = g cos(theta_x) cos(theta_y) + L (cos^2(theta_y) omega_x^2 + omega_y^2)``, so

.. math:: (\\mathrm{diag}(M_x, M_y) + m\\, n_h n_h^T)\\, (\\ddot x, \\ddot y) = (F_x, F_y) + m \\tau n_h,

and the load swings as a spherical pendulum whose support accelerates by ``(a_x, a_y)``:

.. math::
    L \\cos\\theta_y \\ddot\\theta_x = 2 L \\omega_x \\omega_y \\sin\\theta_y - a_x \\cos\\theta_x - g \\sin\\theta_x,
    \\qquad
    L \\ddot\\theta_y = -L \\omega_x^2 \\sin\\theta_y \\cos\\theta_y + a_x \\sin\\theta_x \\sin\\theta_y
    - a_y \\cos\\theta_y - g \\cos\\theta_x \\sin\\theta_y.

Two inputs, each driving its own cart (``effort_input=("Fx", "Fy")``, in the order of the actuated joints);
8 states. The linearisation has two pendulum modes, one per direction (``sqrt(g (M + m) / (M L))`` with
``M = Mx`` and ``My``). The usual uncertain parameter is the rope length ``L``. The residual metric is
``T + V``.
"""
import sympy as sp

from robust_planner.models.base import A_REF, Joint, Model

x, y, tx, ty, vx, vy, wx, wy, Fx, Fy = sp.symbols(
    "x y theta_x theta_y v_x v_y omega_x omega_y Fx Fy", real=True)
Mx, My, m, L, g = sp.symbols("Mx My m L g", positive=True)

nx, ny = sp.sin(tx) * sp.cos(ty), sp.sin(ty)
tau = g * sp.cos(tx) * sp.cos(ty) + L * (sp.cos(ty) ** 2 * wx**2 + wy**2)
bx, by = Fx + m * tau * nx, Fy + m * tau * ny
det = Mx * My + m * (Mx * ny**2 + My * nx**2)
ax = ((My + m * ny**2) * bx - m * nx * ny * by) / det
ay = ((Mx + m * nx**2) * by - m * nx * ny * bx) / det
txdd = (2 * L * wx * wy * sp.sin(ty) - ax * sp.cos(tx) - g * sp.sin(tx)) / (L * sp.cos(ty))
tydd = (-L * wx**2 * sp.sin(ty) * sp.cos(ty) + ax * sp.sin(tx) * sp.sin(ty) - ay * sp.cos(ty)
        - g * sp.cos(tx) * sp.sin(ty)) / L

# the load's velocity: the trolley's plus L dn/dt
load_v = sp.Matrix([vx, vy, 0]) + L * sp.Matrix([
    sp.cos(tx) * sp.cos(ty) * wx - sp.sin(tx) * sp.sin(ty) * wy,
    sp.cos(ty) * wy,
    sp.sin(tx) * sp.cos(ty) * wx + sp.cos(tx) * sp.sin(ty) * wy])
T = (Mx * vx**2 + My * vy**2 + m * (load_v.T * load_v)[0]) / 2
V = m * g * L * (1 - sp.cos(tx) * sp.cos(ty))

MODEL = Model(
    name="xy_crane",
    states=(x, y, tx, ty, vx, vy, wx, wy),
    state_units=("m", "m", "rad", "rad", "m/s", "m/s", "rad/s", "rad/s"),
    inputs=(Fx, Fy),
    input_units=("N", "N"),
    params=(Mx, My, m, L, g),
    nominal=(1.0, 2.0, 0.5, 1.0, 9.81),
    param_units=("kg", "kg", "kg", "m", "m/s^2"),
    f=sp.Matrix([vx, vy, wx, wy, ax, ay, txdd, tydd]),
    joints=(Joint("cart_x", "x", "v_x", actuated=True), Joint("cart_y", "y", "v_y", actuated=True),
            Joint("swing_x", "theta_x", "omega_x"), Joint("swing_y", "theta_y", "omega_y")),
    effort_input=("Fx", "Fy"),
    energy=T + V,
    rigid_effort=((Mx + m) * A_REF, (My + m) * A_REF),  # each cart with the load, moved as one body
    description="XY gantry crane: trolley force Fx, bridge force Fy, load on a rope of length L",
)
