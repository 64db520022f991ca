"""nnsmc: the neural-network sliding-mode controllers of one paper, for the
cart-pendulum, on an analytic model and its MuJoCo twin.

Python API::

    import nnsmc
    cfg = nnsmc.resolve(plant="mujoco", controller="sine", scenario="matched")
    result = nnsmc.run(cfg)
    result.metrics["theta_max"]
"""

from __future__ import annotations

from .versions import VERSION as __version__

from .config import RunConfig, resolve  # noqa: E402
from .errors import InputError, ModelError, NnsmcError, RunFailed  # noqa: E402
from .model import CartPoleParams  # noqa: E402
from . import plugins  # noqa: E402,F401  (NNSMC_PLUGINS and entry points, on a controller name's first miss)
from .runner import RunResult, run, simulate  # noqa: E402
from .scenarios import Scenario, scenario  # noqa: E402
from . import gym as _gym  # noqa: E402  (Gymnasium ids, by name: the environments load when made)
_gym.register_on_import()  # now or after gymnasium's import; never imports it; nothing without it
from .report.video import mediapy_ffmpeg as _mediapy_ffmpeg  # noqa: E402  (mediapy finds our ffmpeg; not imported here)
_mediapy_ffmpeg.install()

__all__ = [
    "CartPoleParams", "InputError", "ModelError", "NnsmcError", "RunConfig", "RunFailed",
    "RunResult", "Scenario", "resolve", "run", "scenario", "simulate", "__version__",
]
