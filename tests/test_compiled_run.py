"""``nnsmc run``'s compiled stretches (kernels.run_one) against its Python loop, row for row.

The runner runs whole stretches of a run in compiled code when the plant and the
controller's law can; ``simulate(..., compiled=False)`` steps every row in Python
with the same law and plant step.  The two must give the same bits, the same
failure reason and the same controller state, whatever stops the run.
"""

from __future__ import annotations

import numpy as np
import pytest

from nnsmc.config import resolve
from nnsmc.controllers import Controller
from nnsmc.controllers.smc import SaturatedSMC
from nnsmc.runner import make_controller, make_plant, simulate

BUILT_IN = ("none", "sine", "smc", "smc-sat", "iansmc", "nnsmc", "lqr", "stsmc")


def _both(cfg, tweak=None):
    """The run of ``cfg`` compiled and in Python: ``(result, controller)`` each (``tweak(controller)`` first)."""
    out = []
    for compiled in (True, False):
        plant, ctrl = make_plant(cfg), make_controller(cfg)
        if tweak is not None:
            tweak(ctrl)
        r = simulate(plant, ctrl, cfg.run["x0"].value, cfg.n_steps, dt=cfg.run["dt"].value, yd=cfg.run["yd"].value,
                     theta_limit=cfg.run["theta_limit"].value, rail=cfg.run["rail"].value,
                     control_every=cfg.control_every, compiled=compiled)
        out.append((r, ctrl))
    return out


def _assert_same(cfg, tweak=None):
    (a, ca), (b, cb) = _both(cfg, tweak)
    assert a.columns == b.columns
    assert a.data.shape == b.data.shape
    assert np.array_equal(a.data, b.data, equal_nan=True)
    assert a.reason == b.reason
    assert a.metrics == b.metrics or all(
        (x == y) or (x != x and y != y) for x, y in zip(a.metrics.values(), b.metrics.values()))
    for name in type(ca).LAW_STATE:
        assert np.array_equal(getattr(ca, name), getattr(cb, name), equal_nan=True)
    assert np.array_equal(np.array(ca.signals, float), np.array(cb.signals, float), equal_nan=True)
    if ca.limit is not None:
        assert (ca.limit.steps, ca.limit.clipped) == (cb.limit.steps, cb.limit.clipped)
    return a


@pytest.mark.parametrize("plant", ["analytic", "mujoco"])
@pytest.mark.parametrize("controller", BUILT_IN)
def test_compiled_run_is_the_python_run_bit_for_bit(plant, controller):
    cfg = resolve(plant=plant, controller=controller, scenario="unmatched", run_values={"duration": 2.0})
    r = _assert_same(cfg)
    assert len(r.data) == cfg.n_steps + 1 and r.reason is None


@pytest.mark.parametrize("plant", ["analytic", "mujoco"])
@pytest.mark.parametrize("controller", ["smc-sat", "iansmc", "nnsmc", "stsmc"])
def test_held_force_and_signals_between_control_steps(plant, controller):
    cfg = resolve(plant=plant, controller=controller, scenario="matched",
                  run_values={"duration": 1.0, "control_period": 0.003})
    assert cfg.control_every == 3
    _assert_same(cfg)


@pytest.mark.parametrize("plant", ["analytic", "mujoco"])
def test_force_limit_counts_as_in_python(plant):
    cfg = resolve(plant=plant, controller="smc-sat", sets={"u_max": "10"}, run_values={"duration": 1.0})
    _assert_same(cfg)
    (r, c), _ = _both(cfg)
    assert 0 < c.limit.clipped < c.limit.steps == len(r.data) - (r.reason is not None)  # a call per finite row


@pytest.mark.parametrize("plant", ["analytic", "mujoco"])
@pytest.mark.parametrize("case, reason", [
    ({"run_values": {"duration": 3.0, "theta_limit": 0.12}}, "exceeds theta_limit"),
    ({"run_values": {"duration": 3.0, "rail": 0.5}}, "left the rail"),
])
def test_failing_mid_run_is_the_python_failure(plant, case, reason):
    r = _assert_same(resolve(plant=plant, controller="smc-sat", **case))
    assert reason in r.reason and 10 < len(r.data) < 3001


@pytest.mark.parametrize("plant", ["analytic", "mujoco"])
def test_non_finite_force_mid_run_is_the_python_failure(plant):
    # LQR gains of 1e308 on position and velocity, the force limited to 10 N: K e = +inf (e = y - yd ~ 3 m, unclipped)
    # is clipped to -10 N until the cart's speed passes -1.8 m/s, then K e + K v = inf - inf is
    # NaN: a finite state, a non-finite force, mid-run
    def huge_gain(c):
        c.gain = np.array([1e308, 1e308, 0.0, 0.0])

    cfg = resolve(plant=plant, controller="lqr", x0=(0.0, -1.75, 0.0, 0.0), sets={"u_max": "10", "e_max": "none"},
                  run_values={"duration": 1.0, "yd": -3.0, "theta_limit": 1e6})
    r = _assert_same(cfg, huge_gain)
    assert "non-finite force" in r.reason and 10 < len(r.data) < cfg.n_steps and np.isfinite(r.data[-1, 1:5]).all()


@pytest.mark.parametrize("plant", ["analytic", "mujoco"])
def test_overflowing_adaptation_is_the_python_failure(plant):
    r = _assert_same(resolve(plant=plant, controller="nnsmc", scenario="matched", sets={"gamma": "1e300"},
                             run_values={"duration": 1.0}))
    assert r.reason and len(r.data) == 3


def test_mujoco_reset_mid_run_is_the_python_failure():
    cfg = resolve(plant="mujoco", controller="sine", sets={"amplitude": "1e14"}, run_values={"duration": 1.0})
    r = _assert_same(cfg)
    assert "MuJoCo" in r.reason and np.isnan(r.data[-1, 1]) and len(r.data) < cfg.n_steps + 1


def test_a_subclass_with_its_own_law_is_not_run_as_the_inherited_one():
    class Halved(SaturatedSMC):
        name = "halved-smc-test"

        def __call__(self, t, x):
            return 0.5 * super().__call__(t, x)

    assert SaturatedSMC.has_compiled_law() and not Halved.has_compiled_law()
    assert not Controller.has_compiled_law()
    cfg = resolve(plant="analytic", controller="smc-sat", run_values={"duration": 0.5})
    ref = make_controller(cfg)
    mine = Halved(ref.p, ref.nominal, ref.dt, ref.yd)
    assert mine.fast() is None
    plant = make_plant(cfg)
    r = simulate(plant, mine, cfg.run["x0"].value, cfg.n_steps, dt=cfg.run["dt"].value, yd=cfg.run["yd"].value)
    u0 = make_controller(cfg)(0.0, cfg.run["x0"].value)
    assert r.u[0] == 0.5 * u0
