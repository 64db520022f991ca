"""The balance reward of nnsmc's environments, in plain Python (no dm_control, no gymnasium).

The house convention is :class:`nnsmc.dmc_env.CartPoleTask`'s reward, dm_control's
cartpole reward built from ``rewards.tolerance``::

    r = upright · centred · small_control                      in [0, 1]
    upright       = (1 + cos θ) / 2
    centred       = (1 + tolerance(y − yd, margin = 2 m)) / 2           (gaussian, 0.1 at the margin)
    small_control = (4 + tolerance(u / u_ref, margin = 1, value_at_margin = 0, 'quadratic')) / 5
    u_ref         = (M + m) g · THETA_REF

``tolerance`` with ``bounds = (0, 0)`` is written out below for the two sigmoids it
uses, with dm_control's arithmetic (tests/test_gym_env.py compares the two).
"""

from __future__ import annotations

import math

THETA_REF = 0.2  # [rad] u_ref = (M + m) g THETA_REF, as in nnsmc.dmc_env (LQR's Bryson reference)
CENTRE_MARGIN = 2.0  # [m] distance from yd at which ``centred`` has fallen to (1 + 0.1) / 2 (nnsmc.dmc_env)
_GAUSS_AT_MARGIN = 0.1  # dm_control's default value_at_margin of the gaussian sigmoid
_GAUSS_SCALE = math.sqrt(-2.0 * math.log(_GAUSS_AT_MARGIN))


def force_reference(M: float, m: float, g: float) -> float:
    """``u_ref = (M + m) g THETA_REF`` [N], the force scale of the control term (42.8 N for the paper's plant)."""
    return (M + m) * g * THETA_REF


def balance_reward(y: float, theta: float, u: float, yd: float, u_ref: float) -> float:
    """The reward of one step: the state ``(y, theta)`` after it and the force ``u`` held over it.

    Parameters
    ----------
    y, theta : float
        Cart position [m] and pole angle from upright [rad].
    u : float
        Force [N].
    yd : float
        Target cart position [m].
    u_ref : float
        Force scale [N] (:func:`force_reference`).
    """
    upright = (1.0 + math.cos(theta)) / 2.0
    d = abs(y - yd) / CENTRE_MARGIN
    centred = (1.0 + (1.0 if d == 0.0 else math.exp(-0.5 * (d * _GAUSS_SCALE) ** 2))) / 2.0
    q = abs(u / u_ref)  # quadratic sigmoid with value 0 at the margin: scale 1
    small = 1.0 if q == 0.0 else (1.0 - q * q if q < 1.0 else 0.0)
    return upright * centred * (4.0 + small) / 5.0
