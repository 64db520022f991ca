"""Plants the runner can drive: the analytic model (RK4) and its MuJoCo twin.

Both implement :class:`Plant`: ``reset(x0)``, ``step(u)`` with ``u`` held over
one time step, ``state()`` returning ``(y, y_dot, theta, theta_dot)``, and
``fault()`` naming anything the plant noticed that invalidates the step.
"""

from __future__ import annotations

from typing import Protocol

from ..model import State


class Plant(Protocol):
    dt: float

    def reset(self, x0: State) -> None: ...

    def step(self, u: float) -> None: ...

    def state(self) -> State: ...

    def fault(self) -> str | None: ...

    def close(self) -> None: ...


PLANT_NAMES = ("analytic", "mujoco")
