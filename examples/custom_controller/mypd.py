"""mypd: a PD law on the paper's sliding surface, as an nnsmc plugin.

``S = alpha1 (c1 e1 + e2) + alpha2 (c2 e3 + e4)`` is itself a PD of the position
and angle errors; this controller pushes it to zero with a proportional gain,
``u = -lam S / g0``, where ``g0 = alpha1 b1 + alpha2 b2`` at upright (nominal
model) turns ``lam`` into the rate [1/s] at which S decays.  S is taken with
the position error clipped to ``±e_max``.  No equivalent control, no switching,
no network: a minimal surface-based law.

    nnsmc run --plugin examples/custom_controller/mypd.py --controller mypd --plant mujoco --out renders/mypd
    pytest examples/custom_controller
"""

from nnsmc.controllers import Controller, register
from nnsmc.controllers.smc import DEFAULT_SURFACE, PAPER_SURFACE, SURFACE_PARAMS
from nnsmc.model import State, terms
from nnsmc.params import Param
from nnsmc.surface import Surface


@register
class MyPD(Controller):
    """``u = -lam S / g0`` on the nominal plant; built and called like every controller (``Controller``)."""

    name = "mypd"
    summary = "PD on the sliding surface S: u = -lam S / (alpha1 b1 + alpha2 b2 at upright)"
    signal_names = ("S",)
    PARAMS = {**SURFACE_PARAMS,  # c1, c2, alpha1, alpha2: smc's surface; nnsmc run checks it
              # chosen: ~9x the pendulum's sqrt(g/L) = 5.7/s; at 25/s a 20 % heavier plant only just converges in time
              "lam": Param(50.0, "chosen", "decay rate of S [1/s]", check="positive"),
              # chosen, as lqr's: a far target must not ask for a force that tips the pole past the singular angle
              "e_max": Param(0.2, "chosen", "position error clip [m]", check="positive")}
    DESIGNS = {"default": DEFAULT_SURFACE, "paper": PAPER_SURFACE}

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.surf = Surface.from_params(self.p)
        _, _, b1, b2 = terms(self.nominal, 0.0, 0.0)  # the nominal model only, never the true plant
        self.g0 = self.surf.alpha1 * b1 + self.surf.alpha2 * b2

    def __call__(self, t: float, x: State) -> float:
        e = min(max(x[0] - self.yd, -self.p["e_max"]), self.p["e_max"])
        S = self.surf.value((self.yd + e, x[1], x[2], x[3]), self.yd)
        self.signals = (S,)
        return -self.p["lam"] * S / self.g0
