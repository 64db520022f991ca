"""Shared fixtures of the nnsmc test suite.

* ``run_cli(*args)``: call ``nnsmc.cli.main`` in-process and return
  ``(status, stdout, stderr)``; argparse's own ``SystemExit`` is turned into a
  status as well, so every bad-input path can be checked the same way.
* ``run_module(*args)``: the same through ``python -m nnsmc`` in a subprocess,
  where a real process matters (tracebacks, "Exception ignored" at exit).
* ``recorder``: a tiny controller class that records its calls (runner tests).
* clean-up: matplotlib figures are closed, and a MuJoCo passive callback
  left installed by a test (the plant is meant to remove it) fails that test.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from typing import Callable

import pytest

import nnsmc.cli
from nnsmc.controllers.base import Controller
from nnsmc.model import CartPoleParams, State


# --- command line -----------------------------------------------------------------
@pytest.fixture
def run_cli(capsys) -> Callable[..., tuple[int, str, str]]:
    """``run_cli("run", "--out", d, ...)`` -> ``(status, stdout, stderr)``."""

    def _run(*args: object) -> tuple[int, str, str]:
        capsys.readouterr()  # drop anything printed before the call
        try:
            status = nnsmc.cli.main([str(a) for a in args])
        except SystemExit as exc:  # argparse errors exit directly
            status = exc.code if isinstance(exc.code, int) else 1
        out, err = capsys.readouterr()
        return status, out, err

    return _run


@pytest.fixture
def run_module(tmp_path) -> Callable[..., subprocess.CompletedProcess]:
    """``python -m nnsmc ARGS`` in a subprocess, with ``tmp_path`` as working directory."""

    def _run(*args: object, timeout: float = 60.0) -> subprocess.CompletedProcess:
        env = dict(os.environ)
        env.pop("PYTHONWARNINGS", None)
        return subprocess.run([sys.executable, "-m", "nnsmc", *map(str, args)], cwd=tmp_path, env=env,
                              capture_output=True, text=True, timeout=timeout)

    return _run


def _assert_one_line_error(status: int, out: str, err: str, expected_status: int = 2) -> str:
    """Bad input: the given status, one ``nnsmc: error:`` line on stderr, no traceback."""
    lines = err.splitlines()
    assert status == expected_status, (status, out, err)
    assert len(lines) == 1, f"expected exactly one line on stderr, got {len(lines)}: {err!r}"
    assert lines[0].startswith("nnsmc: error:"), err
    assert "Traceback" not in err + out
    return lines[0]


@pytest.fixture
def one_line_error() -> Callable[..., str]:
    """``one_line_error(status, out, err)`` asserts the bad-input contract and returns the line."""
    return _assert_one_line_error


# --- controllers for the runner tests ----------------------------------------------
class Recorder(Controller):
    """Records every ``(t, x)`` it is called with; the force is an arbitrary, non-smooth
    function of the call index so that a plant that re-evaluated it inside a step would
    be noticed."""

    name = "test-recorder"
    stabilising = False

    def __init__(self, force: Callable[[int, float, State], float] | None = None, stabilising: bool = False) -> None:
        super().__init__({}, CartPoleParams(), 0.001, 2.0)
        self.calls: list[tuple[float, State]] = []
        self.forces: list[float] = []
        self._force = force or (lambda k, t, x: 3.0 * math.sin(1.7 * k) + 0.5 * x[0])
        self.stabilising = stabilising  # instance attribute shadows the class flag

    def reset(self) -> None:
        self.calls = []
        self.forces = []

    def __call__(self, t: float, x: State) -> float:
        k = len(self.calls)
        self.calls.append((t, tuple(x)))
        u = float(self._force(k, t, x))
        self.forces.append(u)
        return u


@pytest.fixture
def recorder() -> type[Recorder]:
    return Recorder


# --- clean-up ----------------------------------------------------------------------
@pytest.fixture(autouse=True)
def _cleanup():
    yield
    if "matplotlib.pyplot" in sys.modules:
        sys.modules["matplotlib.pyplot"].close("all")
    if "mujoco" in sys.modules:
        mujoco = sys.modules["mujoco"]
        leaked = mujoco.get_mjcb_passive()
        if leaked is not None:
            mujoco.set_mjcb_passive(None)
            pytest.fail("a test left MuJoCo's process-wide passive callback installed")


# Hypothesis budgets: "default" (CI and a plain pytest run) keeps the fuzz test small;
# ``pytest --hypothesis-profile=long tests/test_fuzz.py`` runs it for a long time.
from hypothesis import HealthCheck, settings as _hyp_settings  # noqa: E402

_hyp_settings.register_profile("long", max_examples=3000, deadline=None,
                               suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
