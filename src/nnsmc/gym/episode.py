"""One episode of :func:`nnsmc.runner.simulate` with an agent in the controller's seat.

``simulate`` owns the loop (the plant step, the disturbances, the sensor and
actuator faults, the checks that end a run) and calls its controller at every
control instant.  An agent works the other way round: it is called by nobody,
it calls ``env.step(action)``.  :class:`Episode` joins the two without a second
copy of the loop: ``simulate`` runs in a worker thread with an
:class:`AgentSeat` as its controller, and each call of the seat hands the
measured state to the environment and waits for the agent's force.  The two
threads never run at the same time (each waits on the other's queue), so an
episode is as deterministic as ``nnsmc run``, and the plant may be read from the
environment's thread while the loop waits.

An episode the agent leaves early (``reset``, ``close``, the environment
collected) is ended by :meth:`Episode.stop`: the seat raises :class:`_Stop`
inside ``simulate``, whose ``finally`` closes the plant as after any run.
"""

from __future__ import annotations

import queue
import threading
import weakref
from typing import Any, Callable

from ..controllers.base import Controller
from ..errors import NnsmcError
from ..model import State
from ..runner import RunResult

_STOP = object()  # the agent left: end the loop


class _Stop(BaseException):
    """Raised inside ``simulate`` by the seat when the episode is abandoned (no ``except Exception`` catches it)."""


class AgentSeat(Controller):
    """The controller of ``simulate`` whose force is the agent's action.

    ``stabilising`` decides, as for any controller, whether ``simulate`` holds the run
    to its ``theta_limit``.
    """

    name = "agent"
    summary = "the Gymnasium agent's action"

    def __init__(self, *args: Any, stabilising: bool = True, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.stabilising = stabilising  # type: ignore[misc]  (per seat, not per class)
        self._to_env: queue.SimpleQueue | None = None
        self._to_loop: queue.SimpleQueue | None = None

    def connect(self, to_env: queue.SimpleQueue, to_loop: queue.SimpleQueue) -> None:
        self._to_env, self._to_loop = to_env, to_loop

    def __call__(self, t: float, x: State) -> float:
        assert self._to_env is not None and self._to_loop is not None
        self._to_env.put(("observe", t, tuple(x)))
        u = self._to_loop.get()
        if u is _STOP:
            raise _Stop
        return u


def _drive(run: Callable[[AgentSeat], RunResult], seat: AgentSeat, to_env: queue.SimpleQueue) -> None:
    try:
        result = run(seat)
    except _Stop:
        to_env.put(("stopped", None))
    except BaseException as exc:  # handed to the environment's thread, raised there
        to_env.put(("error", exc))
    else:
        to_env.put(("done", result))


def _stop(thread: threading.Thread, to_loop: queue.SimpleQueue) -> None:
    if thread.is_alive():
        to_loop.put(_STOP)
        thread.join()


class Episode:
    """``run(seat)`` (a call of ``simulate``) in a worker thread, paused at every call of ``seat``.

    Parameters
    ----------
    run : callable
        ``run(seat) -> RunResult``; calls :func:`nnsmc.runner.simulate` with ``seat`` as the controller.
    seat : AgentSeat
    """

    def __init__(self, run: Callable[[AgentSeat], RunResult], seat: AgentSeat) -> None:
        self._to_env: queue.SimpleQueue = queue.SimpleQueue()
        self._to_loop: queue.SimpleQueue = queue.SimpleQueue()
        seat.connect(self._to_env, self._to_loop)
        self.result: RunResult | None = None
        self._thread = threading.Thread(target=_drive, args=(run, seat, self._to_env), daemon=True,
                                        name="nnsmc-gym-episode")
        self._thread.start()
        # an environment dropped mid-episode still ends its loop (the thread holds no reference to self)
        self._finalizer = weakref.finalize(self, _stop, self._thread, self._to_loop)

    @property
    def running(self) -> bool:
        return self.result is None and self._thread.is_alive()

    def next(self) -> tuple[float, State] | None:
        """Wait for the loop: ``(t, x_measured)`` of the next control instant, or ``None`` when
        ``simulate`` has returned (its result is then :attr:`result`)."""
        kind, *payload = self._to_env.get()
        if kind == "observe":
            return payload[0], payload[1]
        self._thread.join()
        if kind == "done":
            self.result = payload[0]
            return None
        if kind == "error":
            raise payload[0]
        raise NnsmcError("the episode was stopped")

    def act(self, u: float) -> None:
        """The force the seat returns to ``simulate`` (a NaN stays NaN: ``simulate`` ends the run on it)."""
        self._to_loop.put(float(u))

    def stop(self) -> None:
        """End the loop now if it is still waiting for an action.  Safe to call twice."""
        self._finalizer()

