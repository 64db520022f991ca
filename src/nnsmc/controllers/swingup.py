"""Energy-based swing-up from hanging (theta = pi), handing over to a stabilising controller.

The pendulum's energy in the cart's frame, zero upright at rest (nominal ``m, l``,
``I = J + m l²``)::

    E = ½ I θ̇² + m g l (cos θ − 1)          (−2 m g l hanging at rest)

With the cart's acceleration ``a`` as input, the pendulum obeys
``I θ̈ = m g l sin θ − m l a cos θ`` (eq. 1, second row), so
``dE/dt = −m l a θ̇ cos θ``.  The law of Åström and Furuta (2000), plus a weak
spring-damper that keeps the cart near ``yd`` on the rail::

    a = a_max sat(k_E E/(m g l)) sgn(θ̇ cos θ) − k_y (y − yd) − k_v ẏ,   |a| ≤ a_max

makes ``dE/dt = m l a_max |sat(·)| |θ̇ cos θ| ≥ 0`` while ``E < 0`` (the cart
terms aside); ``sgn(0) = +1`` kicks the pendulum out of rest.  The force that
gives the nominal cart the acceleration ``a`` is ``u = (a − f1)/b1`` (eq. 2).

**Hand-over**, once: as soon as ``|wrap(θ)| < catch_angle`` and
``|E| < catch_energy · m g l``, the stabilising controller ``catch`` (any
registered controller with ``stabilising = True``, its default design for the
same nominal plant, target ``yd``, the same ``u_max`` if it accepts one) is
reset and from then on computes every force, always given the state with
``θ`` wrapped to ``(−π, π]``.  There is no return to swinging.

:meth:`SwingUp.annotate` adds to the run's metrics ``t_catch`` (hand-over
time), ``t_upright`` (the time from which ``|wrap(θ)| ≤ upright_tol`` holds to
the end) and ``theta_wrapped_final``, and marks the run failed (``diverged``,
with its ``reason``) when no hand-over happened or when the caught controller
lost the pendulum (``|wrap(θ)| > π/2`` after the hand-over); the run itself is
not stopped by these rules.  The controller is not held to ``theta_limit``
(``stabilising = False``); its run defaults are the hanging start
``x0 = (0, 0, π, 0)`` and a rail of ±3 m (``rail``), whose end is a failure.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .. import kernels
from ..errors import InputError
from ..model import PlantConstants, State
from ..params import Param
from .base import Controller
from .limits import U_MAX_PARAM, ForceLimit

LOST_ANGLE = math.pi / 2  # after the hand-over, |wrap(theta)| beyond this means the catch failed
UPRIGHT_TOL = 0.05  # [rad] the "holds |theta| <= 0.05" band of t_upright


def wrap(theta: float) -> float:
    """``theta`` wrapped to ``(-pi, pi]``."""
    w = math.remainder(theta, 2.0 * math.pi)
    return math.pi if w == -math.pi else w


class SwingUp(Controller):
    """Energy-based swing-up (Åström-Furuta) with a one-time hand-over to ``catch``."""

    name = "swingup"
    summary = "energy-based swing-up from hanging, handing over to a stabilising controller (--catch NAME)"
    stabilising = False  # starts at theta = pi: not held to theta_limit (its own failure rules in annotate)
    RUN_DEFAULTS = {
        "x0": ((0.0, 0.0, math.pi, 0.0), "chosen"),
        "rail": (3.0, "chosen"),
    }
    PARAMS = {
        "catch": Param("lqr", "chosen", "the stabilising controller that takes over near upright (any registered "
                       "controller with stabilising = True; its default design)", kind="str"),
        "a_max": Param(4.0, "chosen", "largest cart acceleration of the swing-up [m/s^2] (0.41 g): the paper's "
                       "21.8 kg machine then needs about 90 N", check="positive"),
        "k_energy": Param(5.0, "chosen", "energy gain k_E: the swing saturates at a_max until |E| < m g l / k_E",
                          check="positive"),
        "k_y": Param(1.0, "chosen", "cart spring towards yd during the swing-up [1/s^2]", check="nonneg"),
        "k_v": Param(1.4, "chosen", "cart damping during the swing-up [1/s] (with k_y: damping ratio 0.7)",
                     check="nonneg"),
        "catch_angle": Param(0.3, "chosen", "hand over when |wrap(theta)| < catch_angle [rad] ...", check="positive"),
        "catch_energy": Param(0.1, "chosen", "... and |E| < catch_energy m g l (E = 0 upright at rest)",
                              check="positive"),
        "u_max": U_MAX_PARAM,
    }

    INJECTED = {"catch": "catch"}

    def __init__(self, params: dict[str, Any], nominal, dt: float, yd: float, catch: Controller | None = None) -> None:
        super().__init__(params, nominal, dt, yd)
        p = self.p
        if catch is None:
            raise InputError("swingup needs its catching controller (nnsmc.runner.make_controller builds it)")
        if not type(catch).stabilising or isinstance(catch, SwingUp):
            raise InputError(f"catch = {p['catch']!r} is not allowed: the hand-over needs a stabilising controller")
        self.caught = catch
        self.signal_names = ("energy", "handed_over") + tuple(self.caught.signal_names)
        self._nan_tail = tuple(math.nan for _ in self.caught.signal_names)
        m, lc = nominal.m, nominal.lc
        self._ml = m * lc
        self._mgl = m * nominal.g * lc
        self._inertia = nominal.hinge_inertia
        self._pc = PlantConstants.of(nominal).row()  # what the compiled terms take, once
        self.a_max = float(p["a_max"])
        self.k_e = float(p["k_energy"])
        self.k_y, self.k_v = float(p["k_y"]), float(p["k_v"])
        self.catch_angle = float(p["catch_angle"])
        self.catch_energy = float(p["catch_energy"])
        self.limit = ForceLimit(p["u_max"])
        self.reset()

    def reset(self) -> None:
        self.handed_over = False
        self.t_catch: float | None = None
        self.limit.reset()
        self.caught.reset()
        self.signals = (math.nan, 0.0) + self._nan_tail

    def energy(self, theta: float, theta_dot: float) -> float:
        """``E = ½ I θ̇² + m g l (cos θ − 1)`` of the nominal pendulum [J]; 0 upright at rest."""
        return 0.5 * self._inertia * theta_dot * theta_dot + self._mgl * (math.cos(theta) - 1.0)

    def __call__(self, t: float, x: State) -> float:
        y, yv, th, thv = x
        thw = wrap(th)
        e = self.energy(th, thv)
        if not self.handed_over and abs(thw) < self.catch_angle and abs(e) < self.catch_energy * self._mgl:
            self.handed_over = True
            self.t_catch = t
            self.caught.reset()
        if self.handed_over:
            u = self.caught(t, (y, yv, thw, thv))
            self.signals = (e, 1.0) + tuple(self.caught.signals)
            return self.limit(u)
        a_max = self.a_max
        s = thv * math.cos(th)
        drive = a_max * max(-1.0, min(1.0, self.k_e * e / self._mgl)) * (1.0 if s >= 0.0 else -1.0)
        a = drive - self.k_y * (y - self.yd) - self.k_v * yv
        a = a_max if a > a_max else -a_max if a < -a_max else a
        f1, _, b1, _ = kernels.terms(*self._pc, th, thv)  # eq. 2-3 of the nominal plant
        self.signals = (e, 0.0) + self._nan_tail
        return self.limit((a - f1) / b1)

    def annotate(self, result: Any) -> None:
        """Hand-over and upright times, and the swing-up's failure rules (module docstring)."""
        t = result.t
        th = result.x[:, 2]
        ok = np.isfinite(th)
        thw = np.full_like(th, np.nan)
        thw[ok] = np.remainder(th[ok] + np.pi, 2 * np.pi) - np.pi
        m = result.metrics
        m["t_catch"] = self.t_catch
        m["theta_wrapped_final"] = float(thw[ok][-1]) if ok.any() else None
        out = ~(np.abs(np.nan_to_num(thw, nan=np.inf)) <= UPRIGHT_TOL)
        last_out = np.nonzero(out)[0]
        if last_out.size == 0:
            m["t_upright"] = float(t[0])
        elif last_out[-1] == len(t) - 1:
            m["t_upright"] = None
        else:
            m["t_upright"] = float(t[last_out[-1] + 1])
        if result.reason is not None:
            return
        failure = None
        if self.t_catch is None:
            failure = ("swing-up: no hand-over within the run (|wrap(theta)| < "
                       f"{self.catch_angle:g} rad with |E| < {self.catch_energy:g} m g l never held)", float(t[-1]))
        else:
            after = (t >= self.t_catch) & ok & (np.abs(thw) > LOST_ANGLE)
            if after.any():
                k = int(np.argmax(after))
                failure = (f"swing-up: {self.caught.name} lost the pendulum after the hand-over at t = "
                           f"{self.t_catch:.3f} s (|theta| = {abs(thw[k]):.3g} rad > pi/2 at t = {t[k]:.3f} s)",
                           float(t[k]))
        if failure is not None:
            result.reason = failure[0]
            m["reason"] = failure[0]
            m["diverged"] = True
            m["t_fail"] = failure[1]
