"""The pendubot: the two-link mechanism with the shoulder driven and the elbow passive.

State ``x = (q1, q1', q2, q2')``: x1 the shoulder angle of link 1 from the upright (actuated),
x3 the elbow angle of link 2 relative to link 1 (passive); the input is the shoulder torque.
The mechanism, its constants and its parameters are in :mod:`nnsmc.systems.twolink`; the
derivation and the closed form are in docs/systems/twolink.md.  Upright equilibrium x = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

from .. import kernels
from . import twolink
from ..errors import InputError
from ..params import Param
from .twolink import MASS_NAMES, PARAMS, TwoLinkParams, constants

__all__ = ["NAME", "COORDINATES", "INPUT", "PARAMS", "MASS_NAMES", "U_MAX", "QPOS", "MODEL_FILE", "Params",
           "constants", "terms_closed", "mass_matrix", "bias", "energy", "apply_params", "linearise", "swingup_torque"]

NAME = "pendubot"
SUMMARY = ("pendubot: two links in a vertical plane, the shoulder driven by a motor, the elbow passive, "
           "both balanced upright")
COORDINATES = (("q1", "rad"), ("q1_dot", "rad/s"), ("q2", "rad"), ("q2_dot", "rad/s"))
INPUT = ("tau", "N m")
# The torque limit the RealAIGym pendubot leaderboards set on the shoulder motor
# (leaderboard/pendubot/simulation_v2 and _v3, sim_parameters.py: set_torque_limit([6.0, 0.0])).
U_MAX = 6.0
QPOS = (0, 1)  # the shoulder is the first joint of the MJCF tree
MODEL_FILE = "pendubot.xml"


@dataclass(frozen=True)
class Params(TwoLinkParams):
    """The pendubot's physical parameters: those of :class:`nnsmc.systems.twolink.TwoLinkParams`."""


# the driven joint: the shoulder (joint 0), the elbow (joint 1) passive; the closed form and the state's order
DRIVE = twolink.Drive(kernels.DYN_PENDUBOT, (0, 1))
terms_closed, mass_matrix, bias, energy, linearise = DRIVE.interface()
apply_params = twolink.apply_params  # the parsed models/pendubot.xml

# --- swing-up (optional, docs/systems/twolink.md) ------------------------------------------------
SWINGUP_GAINS: dict[str, Param] = {
    "gain": Param(0.87, "chosen", "energy gain as a fraction of the largest one that keeps the law's denominator "
                  "positive on every state, in (0, 1) [-]; chosen by a grid search on the default links under "
                  "U_MAX (docs/systems/twolink.md, swing-up)", check="positive", high=1.0),
    "wv": Param(2.0, "chosen", "damping rate of link 1, k_v / k_D [1/s]; the same grid search", check="positive"),
    "wx": Param(0.6, "chosen", "stiffness of link 1, k_x / k_D [1/s^2]; the same grid search", check="positive"),
}


def swingup_torque(p: TwoLinkParams, x: Sequence[float], gain: float, u_max: float, *,
                   wv: float = SWINGUP_GAINS["wv"].default, wx: float = SWINGUP_GAINS["wx"].default) -> float:
    """Fantoni, Lozano and Spong's energy law for the pendubot, saturated at ``u_max``.

    With E~ = E - E_top (E_top = theta4 + theta5, the energy upright at rest) and the
    Lyapunov function V = k_E/2 E~² + k_D/2 q1'² + k_x/2 wrap(q1)², the torque

        u = -(k_v q1' + k_x wrap(q1) + k_D f1) / (k_E E~ + k_D b1)

    gives V' = -k_v q1'² while unsaturated: link 1 goes upright and the energy to E_top, i.e.
    link 2 onto its homoclinic orbit towards the upright ("Energy based control of the
    Pendubot", IEEE TAC 45(4), 2000).  Written here with k_D = theta1 and the gains relative
    to it, so that the same numbers serve any mass scale:

        u = -theta1 (wv q1' + wx wrap(q1) + f1) / (gain E~ / (2 E_top) + theta1 b1).

    As b1 >= 1 / theta1 and E~ >= -2 E_top, the denominator is positive on every state iff
    ``gain`` < 1 (FLS's condition on k_D / k_E).

    Returns
    -------
    float
        The shoulder torque [N m], in [-u_max, u_max].
    """
    q1, q1d, q2, q2d = twolink.state_vector(x)
    twolink.check_positive(gain=gain, u_max=u_max, wv=wv, wx=wx)
    if not gain < 1.0:
        raise InputError(f"gain = {gain!r} is not allowed: it must be < 1 (else the law divides by zero on the way up)")
    k = constants(p)
    e_top = k[3] + k[4]
    f1, _, b1, _ = terms_closed(*k, q1, q1d, q2, q2d)
    excess = twolink.joint_energy(p, q1, q2, q1d, q2d) - e_top
    u = -k[0] * (wv * q1d + wx * twolink.wrap(q1) + f1) / (gain * excess / (2.0 * e_top) + k[0] * b1)
    return max(-u_max, min(u_max, u))


# --- what the controller ``swingup`` reads (nnsmc.controllers.swingup; docs/systems/swingup.md) ------
SWINGUP_START = (math.pi, 0.0, 0.0, 0.0)  # both links hanging at rest (q1 = pi, elbow straight)
SWINGUP_DURATION = 10.0  # [s] chosen: the law enters the catch region at ~4.6 s, the catch settles in ~2 s more
SWINGUP_WRAPS = (True, True)  # both joint angles wrap (the target is fixed at x = 0)
swingup_energy = energy  # the law drives the total energy to E_top = theta4 + theta5 (upright at rest)
# [rad/s] chosen: without a bound on the rates the law flies through |q1|, |q2| < 0.3 rad at 2.25 s
# (energy within 10 %) too fast for iansmc, which then loses it; at 2 rad/s (docs/systems/twolink.md's
# "slow enough to be caught") the hand-over is at 4.57 s and iansmc holds both links.
SWINGUP_CATCH_RATE = 2.0
