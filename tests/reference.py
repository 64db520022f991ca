"""An independent Python reference for the tests: classical RK4 of eq. 14, stage by stage.

nnsmc steps its plants with the compiled :func:`nnsmc.kernels.rk4_step`; this is the
textbook form written again on Python floats (with :func:`nnsmc.systems.derivative`), so
the tests can hold the compiled step to it.
"""

from __future__ import annotations

from nnsmc.model import AccelFn, CartPoleParams, State
from nnsmc.systems import derivative


def rk4_step(p: CartPoleParams, x: State, u: float, t: float, dt: float, accel: AccelFn | None = None) -> State:
    """One classical RK4 step of eq. 14 with ``u`` held constant (zero-order hold).

    ``accel(t, y, y_dot, theta, theta_dot)`` returns the scenario's extra
    accelerations; it is evaluated at every stage (times t, t+dt/2, t+dt/2, t+dt),
    exactly as MuJoCo evaluates its passive-force callback under RK4.
    """
    h2 = 0.5 * dt
    if accel is None:
        k1 = derivative(p, x, u)
        x2 = (x[0] + h2 * k1[0], x[1] + h2 * k1[1], x[2] + h2 * k1[2], x[3] + h2 * k1[3])
        k2 = derivative(p, x2, u)
        x3 = (x[0] + h2 * k2[0], x[1] + h2 * k2[1], x[2] + h2 * k2[2], x[3] + h2 * k2[3])
        k3 = derivative(p, x3, u)
        x4 = (x[0] + dt * k3[0], x[1] + dt * k3[1], x[2] + dt * k3[2], x[3] + dt * k3[3])
        k4 = derivative(p, x4, u)
    else:
        k1 = derivative(p, x, u, *accel(t, *x))
        x2 = (x[0] + h2 * k1[0], x[1] + h2 * k1[1], x[2] + h2 * k1[2], x[3] + h2 * k1[3])
        k2 = derivative(p, x2, u, *accel(t + h2, *x2))
        x3 = (x[0] + h2 * k2[0], x[1] + h2 * k2[1], x[2] + h2 * k2[2], x[3] + h2 * k2[3])
        k3 = derivative(p, x3, u, *accel(t + h2, *x3))
        x4 = (x[0] + dt * k3[0], x[1] + dt * k3[1], x[2] + dt * k3[2], x[3] + dt * k3[3])
        k4 = derivative(p, x4, u, *accel(t + dt, *x4))
    w = dt / 6.0
    return (
        x[0] + w * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
        x[1] + w * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
        x[2] + w * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
        x[3] + w * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
    )
