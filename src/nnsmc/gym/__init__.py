"""Gymnasium environments of nnsmc's systems, one id per system, registered from a table.

After ``import nnsmc``::

    import gymnasium as gym
    env = gym.make("nnsmc/CartPendulum-v0", plant="mujoco", scenario="matched", mass_scale=1.2)

``import nnsmc`` does not import gymnasium (about 0.1 s, a tenth of nnsmc's own
import, which every ``nnsmc`` command would pay): :func:`register_on_import`
registers the ids at once when gymnasium is already imported, and otherwise
right after gymnasium's own import, whenever that happens (a one-shot finder on
``sys.meta_path``); without gymnasium installed nothing happens.  The ids are
registered by name (``entry_point`` is a string), so the environment's module,
and mujoco, are imported only when an environment is made.  A new system adds
one row to :data:`ENVIRONMENTS`.  :mod:`nnsmc.gym.reward` is usable without
gymnasium (docs/gymnasium.md).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class EnvironmentRow:
    """One registered environment: its Gymnasium id, its class (``module:Class``) and the system it simulates."""

    env_id: str
    entry_point: str
    system: str


ENVIRONMENTS: tuple[EnvironmentRow, ...] = (
    EnvironmentRow("nnsmc/CartPendulum-v0", "nnsmc.gym.cartpendulum:CartPendulumEnv", "cart-pendulum"),
)


def register() -> tuple[str, ...]:
    """Register every row of :data:`ENVIRONMENTS` with Gymnasium (once); returns the ids now registered.

    Imports gymnasium; without it installed, nothing is registered and ``()`` is returned.
    """
    try:
        import gymnasium
    except ImportError:
        return ()
    for row in ENVIRONMENTS:
        if row.env_id not in gymnasium.registry:  # registering twice would warn "Overriding environment"
            # no max_episode_steps: the environment ends its episodes itself, at ``duration``
            gymnasium.register(id=row.env_id, entry_point=row.entry_point)
    return tuple(row.env_id for row in ENVIRONMENTS)


class _AfterGymnasium:
    """Finds gymnasium as the other finders do, and registers nnsmc's ids once its module has run.

    A meta path finder needs only ``find_spec`` (importlib.abc, 20 ms to import, is not needed).
    """

    def find_spec(self, name: str, path: Any = None, target: Any = None) -> Any:
        if name != "gymnasium":
            return None
        import importlib.util  # here: not imported yet at ``import nnsmc``

        sys.meta_path.remove(self)  # one shot; and find_spec below must not come back here
        spec = importlib.util.find_spec(name)
        loader = spec.loader if spec is not None else None
        if loader is None or not hasattr(loader, "exec_module"):
            return spec
        run = loader.exec_module  # this spec's own loader object: wrapping it touches no other import

        def exec_module(module: Any) -> None:
            run(module)
            register()

        loader.exec_module = exec_module  # type: ignore[method-assign]
        return spec


def register_on_import() -> None:
    """Register now if gymnasium is imported, else when it is (never importing it here)."""
    if sys.modules.get("gymnasium") is not None:
        register()
    elif "gymnasium" not in sys.modules and not any(isinstance(f, _AfterGymnasium) for f in sys.meta_path):
        sys.meta_path.insert(0, _AfterGymnasium())
