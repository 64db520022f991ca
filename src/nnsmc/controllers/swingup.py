"""Energy-based swing-up from hanging, handing over once to a stabilising controller.

One controller, ``swingup``, for every system of the family that has a swing-up law: the
cart-pendulum (its law is here, below) and the systems whose module declares one (the
Furuta pendulum, the pendubot, the acrobot: ``swingup_torque`` and the swing-up attributes
listed under *The systems' swing-up attributes*).  The crane has none (its load starts
hanging, where its task is) and is refused.  docs/systems/swingup.md has the laws, the
measured times and torques on both plants.

**The cart-pendulum** (nominal ``m, l``, ``I = J + m l²``).  The pendulum's energy in the
cart's frame, zero upright at rest::

    E = ½ I θ̇² + m g l (cos θ − 1)          (−2 m g l hanging at rest)

With the cart's acceleration ``a`` as input, the pendulum obeys
``I θ̈ = m g l sin θ − m l a cos θ`` (eq. 1, second row), so
``dE/dt = −m l a θ̇ cos θ``.  The law of Åström and Furuta (2000), plus a weak
spring-damper that keeps the cart near ``yd`` on the rail::

    a = a_max sat(k_E E/(m g l)) sgn(θ̇ cos θ) − k_y (y − yd) − k_v ẏ,   |a| ≤ a_max

makes ``dE/dt = m l a_max |sat(·)| |θ̇ cos θ| ≥ 0`` while ``E < 0`` (the cart
terms aside); ``sgn(0) = +1`` kicks the pendulum out of rest.  The force that
gives the nominal cart the acceleration ``a`` is ``u = (a − f1)/b1`` (eq. 2).

**The other systems**: the module's ``swingup_torque(p, x, gain=..., u_max=..., **gains)``
on the nominal plant (the Furuta pendulum: Åström-Furuta on the pendulum's own energy with a
PD on the arm; the pendubot: Fantoni-Lozano-Spong; the acrobot: Spong's collocated partial
feedback linearisation with energy pumping).  Its gains are parameters of this controller,
named ``<system>_<gain>`` (``furuta_gain``, ``pendubot_wv``, ...; each system reads only its
own), with the module's defaults and sources.

**The catch region and the hand-over**, once.  The system's angles that wrap
(``SWINGUP_WRAPS``: the cart-pendulum's and the Furuta pendulum's ``θ`` only, both angles of
the two-link mechanisms) are wrapped to ``(−π, π]``.  With ``E`` the energy the law pumps,
``E_up`` its value upright at rest and ``ΔE = (E_up − E_hanging) / 2`` (``m g l`` for the
cart-pendulum), the state is in the catch region when

    |wrap(q)| < catch_angle  for every wrapping angle q,   |E − E_up| < catch_energy ΔE,
    and |q̇| < catch_rate for the rate of every wrapping angle.

``catch_rate`` not given (``none``) is the system's ``SWINGUP_CATCH_RATE`` if its module has
one (the pendubot: 2 rad/s), else no bound beyond the energy's: near the upright the energy
bound limits those rates already (by ``sqrt(2 (catch_energy ΔE + ΔV(catch_angle)) / I)``), and
the cart-pendulum's rule stays the one it always had.  The first time it holds,
the stabilising controller ``catch`` (any registered controller with ``stabilising = True``,
its default design for the same system and nominal plant, target ``yd``; ``u_max`` passed on
if it accepts one) is reset and from then on computes every force, always given the state
with the wrapping angles wrapped.  There is no return to swinging.

**Force limit**: ``u_max`` clips every force, the pump's and the catch's.  Not given (``none``),
it is the system's documented actuator limit (its module's ``U_MAX``: 0.05 N m for the
QUBE-Servo 2, 6 N m for the pendubot's and the acrobot's motors), and none for the
cart-pendulum, whose paper gives none (its swing-up is limited by ``a_max``).

:meth:`SwingUp.annotate` adds to the run's metrics ``t_catch`` (hand-over time),
``t_upright`` (the time from which ``|wrap(q)| ≤ upright_tol = 0.05 rad`` holds to the end for
*every* wrapping angle: ``θ`` for the cart-pendulum and the Furuta pendulum, both the shoulder
and the elbow angle for the pendubot and the acrobot, i.e. both links upright),
``theta_wrapped_final`` (``wrap(x3)`` at the end; ``x1_wrapped_final`` too where ``x1`` wraps: the
base metrics' ``y_err_*`` count whole turns of it), and marks the run failed (``diverged``, with
its ``reason``) when no hand-over happened or when the caught controller lost the system (a
wrapping angle beyond ``π/2`` after the hand-over); the run itself is not stopped by these rules.
The controller is not held to ``theta_limit`` (``stabilising = False``).  Its run defaults (:meth:`SwingUp.run_defaults_for`): the
cart-pendulum hangs at ``x0 = (0, 0, π, 0)`` on a rail of ±3 m (``rail``, whose end is a
failure); the others start at their module's ``SWINGUP_START`` and run ``SWINGUP_DURATION``.

The systems' swing-up attributes (module of :mod:`nnsmc.systems`), all read here, none named:

``swingup_torque``
    The pump (above).
``SWINGUP_GAINS``
    ``{name: Param}`` of its gains beyond ``u_max``.
``SWINGUP_START``, ``SWINGUP_DURATION``
    The run's default start (hanging) and length [s].
``SWINGUP_WRAPS``
    ``(x1 wraps, x3 wraps)``.
``SWINGUP_CATCH_RATE`` (optional)
    The default of ``catch_rate`` [rad/s].
``swingup_energy(p, x)``
    The energy the pump drives to its upright value [J].
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any, Callable

import numpy as np

from .. import kernels, systems
from ..errors import InputError
from ..resources import row_chunks
from ..model import PlantConstants, State
from ..params import Param
from .base import Controller
from .limits import ForceLimit

LOST_ANGLE = math.pi / 2  # after the hand-over, |wrap(angle)| beyond this means the catch failed
UPRIGHT_TOL = 0.05  # [rad] the "holds |theta| <= 0.05" band of t_upright


def wrap(theta: float) -> float:
    """``theta`` wrapped to ``(-pi, pi]``."""
    w = math.remainder(theta, 2.0 * math.pi)
    return math.pi if w == -math.pi else w


def _module_law(name: str) -> bool:
    """Whether the system ``name``'s module declares a swing-up law."""
    return hasattr(systems.get(name).mod, "swingup_torque")


# The cart-pendulum's law is in this file; the others are their modules'.  The crane has none.
_OWN = "cartpole"
_MODULE_SYSTEMS = tuple(n for n in systems.SYSTEMS if _module_law(n))


def _gain_params() -> dict[str, Param]:
    """The module laws' gains, ``<system>_<gain>``, with the modules' defaults, sources and checks."""
    out: dict[str, Param] = {}
    for sys_name in _MODULE_SYSTEMS:
        for gain, decl in systems.get(sys_name).mod.SWINGUP_GAINS.items():
            out[f"{sys_name}_{gain}"] = replace(decl, doc=f"{sys_name} swing-up: {decl.doc}")
    return out


U_MAX_SWINGUP = Param(None, "chosen", "force limit [N or N m] on every force (the pump's and the catch's); none = the "
                      "system's documented actuator limit (nnsmc.systems: U_MAX of its module, e.g. 0.05 N m for the "
                      "QUBE-Servo 2 Furuta pendulum, 6 N m for the pendubot and the acrobot), unlimited for the "
                      "cart-pendulum (the paper gives none)", check="positive", optional=True)


class _CartPump:
    """The cart-pendulum's Åström-Furuta law on the cart's acceleration (module docstring)."""

    wraps = (False, True)

    def __init__(self, p: dict[str, Any], nominal: Any, yd: float) -> None:
        m, lc = nominal.m, nominal.lc
        self._mgl = m * nominal.g * lc
        self._inertia = nominal.hinge_inertia
        self._pc = PlantConstants.of(nominal).row()  # what the compiled terms take, once
        self.a_max = float(p["a_max"])
        self.k_e = float(p["k_energy"])
        self.k_y, self.k_v = float(p["k_y"]), float(p["k_v"])
        self.yd = yd
        self.e_up = 0.0
        self.e_scale = self._mgl

    def energy(self, x: State) -> float:
        """``E = ½ I θ̇² + m g l (cos θ − 1)`` of the nominal pendulum [J]; 0 upright at rest."""
        th, thv = x[2], x[3]
        return 0.5 * self._inertia * thv * thv + self._mgl * (math.cos(th) - 1.0)

    def __call__(self, x: State, e: float) -> float:
        y, yv, th, thv = x
        a_max = self.a_max
        s = thv * math.cos(th)
        drive = a_max * max(-1.0, min(1.0, self.k_e * e / self._mgl)) * (1.0 if s >= 0.0 else -1.0)
        a = drive - self.k_y * (y - self.yd) - self.k_v * yv
        a = a_max if a > a_max else -a_max if a < -a_max else a
        f1, _, b1, _ = kernels.terms(*self._pc, th, thv)  # eq. 2-3 of the nominal plant
        return (a - f1) / b1


class _ModulePump:
    """The system module's ``swingup_torque`` on the nominal plant, with this controller's gains."""

    def __init__(self, system: systems.System, p: dict[str, Any], nominal: Any, u_max: float | None) -> None:
        mod = system.mod
        self.wraps = tuple(bool(w) for w in mod.SWINGUP_WRAPS)
        gains = {g: float(p[f"{system.name}_{g}"]) for g in mod.SWINGUP_GAINS}
        self._energy: Callable[[Any, Any], float] = mod.swingup_energy
        self._nominal = nominal
        torque = mod.swingup_torque
        lim = math.inf if u_max is None else float(u_max)
        self._torque = lambda x: torque(nominal, x, u_max=lim, **gains)
        self._torque(mod.SWINGUP_START)  # the law's own checks of its gains, before the run
        self.e_up = float(mod.swingup_energy(nominal, (0.0, 0.0, 0.0, 0.0)))
        self.e_scale = 0.5 * (self.e_up - float(mod.swingup_energy(nominal, _rest(mod.SWINGUP_START))))
        if not self.e_scale > 0.0:
            raise InputError(f"the {system.name}'s swing-up energy upright ({self.e_up:g} J) is not above its "
                             f"hanging one: the catch region's energy scale must be > 0")

    def energy(self, x: State) -> float:
        return float(self._energy(self._nominal, x))

    def __call__(self, x: State, e: float) -> float:  # noqa: ARG002 (the module's law computes its own energy)
        return float(self._torque(x))


def _rest(x: Any) -> tuple[float, float, float, float]:
    """``x`` with its rates set to zero (the hanging start may carry a nudge)."""
    return (float(x[0]), 0.0, float(x[2]), 0.0)


class SwingUp(Controller):
    """Energy-based swing-up with a one-time hand-over to ``catch`` (module docstring)."""

    name = "swingup"
    # The cart-pendulum (its law is here) and every system whose module declares one; not the crane.
    SYSTEMS = (_OWN,) + _MODULE_SYSTEMS
    summary = "energy-based swing-up from hanging, handing over to a stabilising controller (--catch NAME)"
    stabilising = False  # starts hanging: not held to theta_limit (its own failure rules in annotate)
    RUN_DEFAULTS = {  # the cart-pendulum's (run_defaults_for gives every system's)
        "x0": ((0.0, 0.0, math.pi, 0.0), "chosen"),
        "rail": (3.0, "chosen"),
    }
    PARAMS = {
        "catch": Param("lqr", "chosen", "the stabilising controller that takes over near upright (any registered "
                       "controller with stabilising = True; its default design)", kind="str"),
        "a_max": Param(4.0, "chosen", "cart-pendulum: largest cart acceleration of the swing-up [m/s^2] (0.41 g): "
                       "the paper's 21.8 kg machine then needs about 90 N", check="positive"),
        "k_energy": Param(5.0, "chosen", "cart-pendulum: energy gain k_E: the swing saturates at a_max until "
                          "|E| < m g l / k_E", check="positive"),
        "k_y": Param(1.0, "chosen", "cart-pendulum: cart spring towards yd during the swing-up [1/s^2]",
                     check="nonneg"),
        "k_v": Param(1.4, "chosen", "cart-pendulum: cart damping during the swing-up [1/s] (with k_y: damping "
                     "ratio 0.7)", check="nonneg"),
        **_gain_params(),
        "catch_angle": Param(0.3, "chosen", "hand over when |wrap(q)| < catch_angle [rad] for every wrapping angle "
                             "(the passive one; both for the two-link mechanisms) ...", check="positive"),
        "catch_energy": Param(0.1, "chosen", "... and |E - E_up| < catch_energy dE, dE = (E_up - E_hanging) / 2 "
                              "(m g l for the cart-pendulum; E the energy the swing-up pumps) ...",
                              check="positive"),
        "catch_rate": Param(None, "chosen", "... and the rate of every wrapping angle below catch_rate [rad/s]; "
                            "none = the system's own bound (SWINGUP_CATCH_RATE of its module: 2 rad/s for the "
                            "pendubot, whose law otherwise flies through the region at 2.3 s faster than iansmc can "
                            "catch), else no bound beyond the energy's", check="positive", optional=True),
        "u_max": U_MAX_SWINGUP,
    }

    INJECTED = {"catch": "catch"}

    @classmethod
    def run_defaults_for(cls, system_name: str) -> dict[str, tuple[Any, str]]:
        """Run defaults on ``system_name``: the hanging start and, for the others, the duration.

        The cart-pendulum keeps :data:`RUN_DEFAULTS` (hanging at rest, a ±3 m rail); a system
        with a module law starts at its ``SWINGUP_START`` and runs ``SWINGUP_DURATION`` seconds.
        """
        if system_name not in cls.SYSTEMS:
            raise InputError(f"controller {cls.name} is written for the {', '.join(cls.SYSTEMS)} only, "
                             f"not the {system_name}")
        mod = systems.get(system_name).mod
        if not hasattr(mod, "swingup_torque"):  # the cart-pendulum: the law in this file
            return dict(cls.RUN_DEFAULTS)
        return {"x0": (tuple(float(v) for v in mod.SWINGUP_START), "chosen"),
                "duration": (float(mod.SWINGUP_DURATION), "chosen")}

    def __init__(self, params: dict[str, Any], nominal: Any, dt: float, yd: float,
                 catch: Controller | None = None) -> None:
        super().__init__(params, nominal, dt, yd)
        p = self.p
        if catch is None:
            raise InputError("swingup needs its catching controller (nnsmc.runner.make_controller builds it)")
        if not type(catch).stabilising or isinstance(catch, SwingUp):
            raise InputError(f"catch = {p['catch']!r} is not allowed: the hand-over needs a stabilising controller")
        system = systems.of(nominal)
        if system.name not in self.SYSTEMS:
            raise InputError(f"controller {self.name} is written for the {', '.join(self.SYSTEMS)} only, "
                             f"not the {system.name}")
        self.system = system
        self.caught = catch
        self.signal_names = ("energy", "handed_over") + tuple(self.caught.signal_names)
        self._nan_tail = tuple(math.nan for _ in self.caught.signal_names)
        u_max = p["u_max"] if p["u_max"] is not None else system.u_max
        self.limit = ForceLimit(u_max)
        # the system module's law if it has one, else the cart-pendulum's (the only other in SYSTEMS)
        self.pump = (_ModulePump(system, p, nominal, u_max) if hasattr(system.mod, "swingup_torque")
                     else _CartPump(p, nominal, self.yd))
        self.wraps = self.pump.wraps
        self.catch_angle = float(p["catch_angle"])
        self.catch_energy = float(p["catch_energy"])
        rate = p["catch_rate"] if p["catch_rate"] is not None else getattr(system.mod, "SWINGUP_CATCH_RATE", None)
        self.catch_rate = math.inf if rate is None else float(rate)
        self._e_band = self.catch_energy * self.pump.e_scale
        self.reset()

    def reset(self) -> None:
        self.handed_over = False
        self.t_catch: float | None = None
        self.limit.reset()
        self.caught.reset()
        self.signals = (math.nan, 0.0) + self._nan_tail

    def energy(self, theta: float, theta_dot: float) -> float:
        """The pumped energy at ``x = (0, 0, theta, theta_dot)`` [J]: the cart-pendulum's
        ``E = ½ I θ̇² + m g l (cos θ − 1)`` (0 upright at rest); any system: ``self.pump.energy(x)``."""
        return self.pump.energy((0.0, 0.0, theta, theta_dot))

    def in_catch_region(self, x: State, e: float) -> bool:
        """Whether ``x`` (wrapping angles already wrapped) with energy ``e`` is in the catch region."""
        if not abs(e - self.pump.e_up) < self._e_band:
            return False
        lim, rate = self.catch_angle, self.catch_rate
        for i, wraps in zip((0, 2), self.wraps):
            if wraps and not (abs(x[i]) < lim and abs(x[i + 1]) < rate):
                return False
        return True

    def __call__(self, t: float, x: State) -> float:
        x1, x2, x3, x4 = x
        w1, w3 = self.wraps
        xw = (wrap(x1) if w1 else x1, x2, wrap(x3) if w3 else x3, x4)
        e = self.pump.energy(x)
        if not self.handed_over and self.in_catch_region(xw, e):
            self.handed_over = True
            self.t_catch = t
            self.caught.reset()
        if self.handed_over:
            u = self.caught(t, xw)
            self.signals = (e, 1.0) + tuple(self.caught.signals)
            return self.limit(u)
        self.signals = (e, 0.0) + self._nan_tail
        return self.limit(self.pump(x, e))

    def annotate(self, result: Any) -> None:
        """Hand-over and upright times, and the swing-up's failure rules (module docstring)."""
        t = result.t
        n = len(t)
        cols = [i for i, w in zip((0, 2), self.wraps) if w]  # the wrapping angles' columns of x
        th_last = x1_last = None  # the last finite theta (rows with finite wrapping angles) and x1
        last_out = -1  # the last row off upright
        lost = None  # the first row after the hand-over with a wrapping angle beyond LOST_ANGLE
        for first, end in row_chunks(n):  # a long (spooled) run is read a chunk at a time
            x = result.x[first:end]
            xs = x[:, cols]
            ok = np.all(np.isfinite(xs), axis=1)
            xw = np.full_like(xs, np.nan)
            xw[ok] = np.remainder(xs[ok] + np.pi, 2 * np.pi) - np.pi
            worst = np.max(np.abs(np.nan_to_num(xw, nan=np.inf)), axis=1)  # the farthest wrapping angle, per row
            if ok.any():
                th_last = float(x[:, 2][ok][-1])
            x1 = x[:, 0][np.isfinite(x[:, 0])]
            if x1.size:
                x1_last = float(x1[-1])
            out = np.nonzero(~(worst <= UPRIGHT_TOL))[0]
            if out.size:
                last_out = first + int(out[-1])
            if lost is None and self.t_catch is not None:
                after = (t[first:end] >= self.t_catch) & ok & (worst > LOST_ANGLE)
                if after.any():
                    j = int(np.argmax(after))
                    lost = (first + j, float(worst[j]))
        m = result.metrics
        m["t_catch"] = self.t_catch
        m["theta_wrapped_final"] = (float(np.remainder(th_last + np.pi, 2 * np.pi) - np.pi)
                                    if th_last is not None else None)
        if self.wraps[0]:  # the base metrics' x1 errors count whole turns (the acrobot's elbow may make one)
            m["x1_wrapped_final"] = (float(np.remainder(x1_last + np.pi, 2 * np.pi) - np.pi)
                                     if x1_last is not None else None)
        if last_out < 0:
            m["t_upright"] = float(t[0])
        elif last_out == n - 1:
            m["t_upright"] = None
        else:
            m["t_upright"] = float(t[last_out + 1])
        if result.reason is not None:
            return
        failure = None
        what = self.system.coordinate_names
        angles = " and ".join(what[c] for c in (0, 2) if self.wraps[c // 2])
        if self.t_catch is None:
            rule = f"|wrap({angles})| < {self.catch_angle:g} rad with |E - E_up| < {self.catch_energy:g} dE"
            if math.isfinite(self.catch_rate):
                rule += f" and rates < {self.catch_rate:g} rad/s"
            failure = (f"swing-up: no hand-over within the run ({rule} never held)", float(t[-1]))
        elif lost is not None:
            k, w = lost
            failure = (f"swing-up: {self.caught.name} lost the {self.system.name} after the hand-over at t = "
                       f"{self.t_catch:.3f} s (|wrap({angles})| up to {w:.3g} rad > pi/2 at "
                       f"t = {t[k]:.3f} s)", float(t[k]))
        if failure is not None:
            result.reason = failure[0]
            m["reason"] = failure[0]
            m["diverged"] = True
            m["t_fail"] = failure[1]
