"""The acrobot: the two-link mechanism with the elbow driven and the shoulder passive.

State ``x = (q2, q2', q1, q1')``: x1 the elbow angle of link 2 relative to link 1 (actuated),
x3 the shoulder angle of link 1 from the upright (passive); the input is the elbow torque.
The MJCF tree has the shoulder first, so ``QPOS = (1, 0)``.  The mechanism, its constants and
its parameters are in :mod:`nnsmc.systems.twolink` (the same links as the pendubot: the
RealAIGym double pendulum, whose acrobot leaderboards use the same identified set); the
derivation and the closed form are in docs/systems/twolink.md.  Upright equilibrium x = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

from .. import kernels
from . import twolink
from ..params import Param
from .twolink import MASS_NAMES, PARAMS, TwoLinkParams, constants

__all__ = ["NAME", "COORDINATES", "INPUT", "PARAMS", "MASS_NAMES", "U_MAX", "QPOS", "MODEL_FILE", "Params",
           "constants", "terms_closed", "mass_matrix", "bias", "energy", "apply_params", "linearise", "swingup_torque"]

NAME = "acrobot"
SUMMARY = ("acrobot: two links in a vertical plane, the elbow driven by a motor, the shoulder passive, "
           "both balanced upright")
COORDINATES = (("q2", "rad"), ("q2_dot", "rad/s"), ("q1", "rad"), ("q1_dot", "rad/s"))
INPUT = ("tau", "N m")
# The torque limit the RealAIGym acrobot leaderboards set on the elbow motor
# (leaderboard/acrobot/simulation_v2/sim_parameters.py: set_torque_limit([0.0, 6.0])).
U_MAX = 6.0
QPOS = (1, 0)  # actuated elbow = qpos[1], passive shoulder = qpos[0]
MODEL_FILE = "acrobot.xml"


@dataclass(frozen=True)
class Params(TwoLinkParams):
    """The acrobot's physical parameters: those of :class:`nnsmc.systems.twolink.TwoLinkParams`."""


# the driven joint: the elbow (joint 1), the shoulder (joint 0) passive; the closed form and the state's order
DRIVE = twolink.Drive(kernels.DYN_ACROBOT, (1, 0))
terms_closed, mass_matrix, bias, energy, linearise = DRIVE.interface()
apply_params = twolink.apply_params  # the parsed models/acrobot.xml

# --- swing-up (optional, docs/systems/twolink.md) ------------------------------------------------
SWINGUP_GAINS: dict[str, Param] = {
    "gain": Param(46.0, "chosen", "energy-pumping gain [1/s]: the elbow's desired acceleration gets "
                  "gain (E - E_top) / E_top q1'; chosen by a grid search on the default links under U_MAX "
                  "(docs/systems/twolink.md, swing-up)", check="positive"),
    "kp": Param(20.0, "chosen", "elbow stiffness [1/s^2] of the collocated linearisation; the same grid search",
                check="positive"),
    "kd": Param(10.0, "chosen", "elbow damping [1/s] of the collocated linearisation; the same grid search",
                check="positive"),
}


def swingup_torque(p: TwoLinkParams, x: Sequence[float], gain: float, u_max: float, *,
                   kp: float = SWINGUP_GAINS["kp"].default, kd: float = SWINGUP_GAINS["kd"].default) -> float:
    """Spong's collocated partial feedback linearisation with energy pumping, saturated at ``u_max``.

    The elbow (x1 = q2) is made to follow ``q2'' = v`` exactly, ``u = (v - f1) / b1``, with

        v = -kp wrap(q2) - kd q2' + gain (E - E_top) / E_top q1',

    E the energy, E_top = theta4 + theta5 its value upright at rest: the PD keeps link 2 in
    line with link 1 while the last term pumps energy into the shoulder's swing (Spong 1995,
    "The swing up control problem for the acrobot"; Tedrake, Underactuated Robotics, ch. 3).
    The energy is measured relative to E_top so that the same gains serve any mass scale.
    At the hanging rest every term is zero: that equilibrium needs a nudge.

    Returns
    -------
    float
        The elbow torque [N m], in [-u_max, u_max].
    """
    q2, q2d, q1, q1d = twolink.state_vector(x)
    twolink.check_positive(gain=gain, u_max=u_max, kp=kp, kd=kd)
    k = constants(p)
    f1, _, b1, _ = terms_closed(*k, q2, q2d, q1, q1d)
    e_top = k[3] + k[4]
    excess = (twolink.joint_energy(p, q1, q2, q1d, q2d) - e_top) / e_top
    v = -kp * twolink.wrap(q2) - kd * q2d + gain * excess * q1d
    return max(-u_max, min(u_max, (v - f1) / b1))


# --- what the controller ``swingup`` reads (nnsmc.controllers.swingup; docs/systems/swingup.md) ------
# Both links hanging (q1 = pi, elbow straight) with the nudge q1' = 0.01 rad/s: the hanging rest is an
# equilibrium of the law (every term of v vanishes there), docs/systems/twolink.md.
SWINGUP_START = (0.0, 0.0, math.pi, 0.01)
SWINGUP_DURATION = 10.0  # [s] chosen: the law enters the catch region at ~3.4 s
SWINGUP_WRAPS = (True, True)  # both joint angles wrap (the target is fixed at x = 0)
swingup_energy = energy  # the law drives the total energy to E_top = theta4 + theta5 (upright at rest)
