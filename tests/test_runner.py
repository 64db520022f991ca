"""The closed loop: zero-order hold, step-count time, divergence, metrics."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

import nnsmc
from nnsmc import metrics
from nnsmc.metrics import METRIC_KEYS, SETTLING_BAND
from nnsmc.model import CartPoleParams
from reference import rk4_step
from nnsmc.plants.analytic import AnalyticPlant
from nnsmc.plants.mujoco_plant import MujocoPlant, build_model
from nnsmc.runner import BASE_COLUMNS, simulate
from nnsmc.scenarios import Scenario, scenario

PAPER = CartPoleParams()
X0 = (0.0, 0.0, 0.1, 0.0)
PLANTS = ("analytic", "mujoco")


def make(plant: str, dt: float = 0.001, sc: Scenario | None = None):
    cls = AnalyticPlant if plant == "analytic" else MujocoPlant
    return cls(PAPER, sc or Scenario(), dt)


# --- zero-order hold ----------------------------------------------------------------
@pytest.mark.parametrize("plant", PLANTS)
def test_controller_called_once_per_step_at_t_k(plant, recorder):
    n, dt = 200, 0.001
    ctrl = recorder()
    result = simulate(make(plant, dt), ctrl, X0, n, dt=dt, yd=2.0)
    assert not result.diverged
    assert len(ctrl.calls) == n + 1
    assert [t for t, _ in ctrl.calls] == [k * dt for k in range(n + 1)]
    assert result.data.shape == (n + 1, len(BASE_COLUMNS))
    # Row k holds exactly the state the controller saw at t_k and the force it returned.
    assert [tuple(row) for row in result.x] == [x for _, x in ctrl.calls]
    assert result.u.tolist() == ctrl.forces
    assert ctrl.calls[0][1] == X0


def test_analytic_plant_holds_u_over_the_step(recorder):
    # x_{k+1} must be one RK4 step from x_k with u_k held (bit-for-bit: same arithmetic).
    dt = 0.001
    ctrl = recorder()
    result = simulate(make("analytic", dt), ctrl, X0, 100, dt=dt, yd=2.0)
    for k in range(100):
        expected = rk4_step(PAPER, tuple(result.x[k]), result.u[k], k * dt, dt)
        assert tuple(result.x[k + 1]) == expected, k


def test_mujoco_plant_holds_u_over_the_step(recorder):
    # A bare MuJoCo model stepped with ctrl = u_k gives exactly the recorded x_{k+1}.
    dt = 0.001
    ctrl = recorder()
    result = simulate(make("mujoco", dt), ctrl, X0, 100, dt=dt, yd=2.0)
    model = build_model(PAPER, dt)
    data = mujoco.MjData(model)
    data.qpos[:] = (X0[0], X0[2])
    data.qvel[:] = (X0[1], X0[3])
    for k in range(100):
        data.ctrl[0] = result.u[k]
        mujoco.mj_step(model, data)
        assert (data.qpos[0], data.qvel[0], data.qpos[1], data.qvel[1]) == tuple(result.x[k + 1]), k


# --- time from the step count ---------------------------------------------------------
@pytest.mark.parametrize("plant", PLANTS)
def test_time_is_step_count_times_dt_dyadic(plant, recorder):
    dt, n = 2**-9, 1024  # exactly representable: every comparison below is exact
    p = make(plant, dt)
    result = simulate(p, recorder(), X0, n, dt=dt, yd=2.0)
    assert result.t[-1] == n * dt == 2.0
    assert np.array_equal(result.t, np.arange(n + 1) * dt)
    if plant == "mujoco":
        assert p.model.opt.timestep == dt and p.data.time == 2.0


def test_time_is_not_accumulated(recorder):
    dt, n = 0.005, 400
    accumulated = 0.0
    for _ in range(n):
        accumulated += dt
    assert accumulated != 2.0  # 1.9999999999999793: what `t += dt` would give
    result = simulate(make("analytic", dt), recorder(), X0, n, dt=dt, yd=2.0)
    assert result.t[-1] == 2.0
    assert result.t.tolist() == [k * dt for k in range(n + 1)]


def test_config_steps_from_duration_and_dt():
    cfg = nnsmc.resolve(controller="sine", run_values={"duration": "2", "dt": "0.005"})
    result = nnsmc.run(cfg)
    assert cfg.n_steps == 400 and len(result.t) == 401 and result.t[-1] == 2.0


# --- divergence ------------------------------------------------------------------------
@pytest.mark.parametrize("plant", PLANTS)
def test_nan_force_ends_run_at_that_step(plant, recorder):
    dt, k_bad = 0.001, 37
    ctrl = recorder(force=lambda k, t, x: math.nan if k == k_bad else 1.0)
    p = make(plant, dt)
    result = simulate(p, ctrl, X0, 200, dt=dt, yd=2.0)
    assert result.diverged
    assert result.metrics["t_fail"] == k_bad * dt
    assert "non-finite force" in result.reason
    assert len(result.t) == k_bad + 1 and len(ctrl.calls) == k_bad + 1  # nothing after it
    assert np.isnan(result.u[-1]) and np.all(np.isfinite(result.data[:-1]))
    assert np.all(np.isfinite(result.x[-1]))  # the state at t_fail is still the real one
    if plant == "mujoco":
        # The NaN never reached MuJoCo (it would have been treated as 0 with a warning).
        assert p.data.warning[mujoco.mjtWarning.mjWARN_BADCTRL].number == 0


@pytest.mark.parametrize("plant", PLANTS)
@pytest.mark.parametrize("bad", [math.inf, -math.inf, math.nan])
def test_non_finite_initial_state_diverges_at_t0(plant, bad, recorder):
    ctrl = recorder()
    result = simulate(make(plant), ctrl, (0.0, 0.0, bad, 0.0), 100, dt=0.001, yd=2.0)
    assert result.diverged
    assert result.metrics["t_fail"] == 0.0
    assert result.reason == "non-finite state"
    assert len(result.t) == 1 and ctrl.calls == []  # the controller never saw it
    assert set(result.metrics) == set(METRIC_KEYS) | {"reason"}


def test_state_overflowing_inside_a_step_is_reported(recorder):
    ctrl = recorder(force=lambda k, t, x: 1e20 if k >= 5 else 0.0)
    result = simulate(make("analytic"), ctrl, X0, 100, dt=0.001, yd=2.0)
    assert result.diverged and result.reason == "non-finite state"


@pytest.mark.parametrize("plant", PLANTS)
def test_theta_limit_applies_to_stabilising_controllers_only(plant, recorder):
    dt, n, lim = 0.001, 1000, math.pi / 2
    # u = 0 for both; only the `stabilising` flag differs.
    open_loop = simulate(make(plant, dt), recorder(force=lambda k, t, x: 0.0), X0, n, dt=dt, yd=2.0,
                         theta_limit=lim)
    assert not open_loop.diverged and len(open_loop.t) == n + 1
    fallen = np.abs(open_loop.x[:, 2]) > lim
    assert fallen.any(), "the pendulum did not fall within 1 s: the test would be trivial"
    k_fall = int(np.argmax(fallen))  # measured: 0.594 s

    stab = simulate(make(plant, dt), recorder(force=lambda k, t, x: 0.0, stabilising=True), X0, n, dt=dt,
                    yd=2.0, theta_limit=lim)
    assert stab.diverged and "theta_limit" in stab.reason
    assert stab.metrics["t_fail"] == k_fall * dt
    assert np.array_equal(stab.x[:-1], open_loop.x[:k_fall])

    # No limit at all: the stabilising controller runs to the end as well.
    free = simulate(make(plant, dt), recorder(force=lambda k, t, x: 0.0, stabilising=True), X0, n, dt=dt, yd=2.0)
    assert not free.diverged


def test_open_loop_none_controller_runs_to_the_end_through_the_api():
    cfg = nnsmc.resolve(controller="none", run_values={"duration": "1"})
    assert cfg.run["theta_limit"].value == pytest.approx(math.pi / 2)
    result = nnsmc.run(cfg)
    assert not result.diverged and result.t[-1] == 1.0
    assert result.metrics["theta_max"] > math.pi  # it fell and swung through the bottom


def test_paper_surface_smc_falls_and_is_stopped_by_the_theta_limit():
    # docs/paper.md §4: the printed surface is inadmissible; the pendulum falls within a second.
    result = nnsmc.run(nnsmc.resolve(controller="smc", design="paper", run_values={"duration": "2"}))
    assert result.diverged and "theta_limit" in result.reason
    assert 0.0 < result.metrics["t_fail"] < 1.0  # measured 0.582 s
    assert result.metrics["settling_time_y"] is None


def test_plant_callback_is_removed_after_a_perturbed_mujoco_run(recorder):
    simulate(make("mujoco", sc=scenario("matched")), recorder(), X0, 10, dt=0.001, yd=2.0)
    assert mujoco.get_mjcb_passive() is None


# --- metrics -----------------------------------------------------------------------------
def test_metric_keys_are_exactly_the_declared_ones(recorder):
    result = simulate(make("analytic"), recorder(), X0, 50, dt=0.001, yd=2.0)
    assert set(result.metrics) == set(METRIC_KEYS) | {"reason"}
    assert len(result.metrics) == len(METRIC_KEYS) + 1
    assert result.metrics["reason"] is None and result.metrics["diverged"] is False
    bad = simulate(make("analytic"), recorder(force=lambda k, t, x: math.nan if k == 3 else 0.0), X0, 50,
                   dt=0.001, yd=2.0)
    assert set(bad.metrics) == set(METRIC_KEYS) | {"reason"} and bad.metrics["reason"] == bad.reason


def hand(n: int = 101, dt: float = 0.01, y=None, theta=None, u=None):
    t = np.arange(n) * dt
    x = np.zeros((n, 4))
    if y is not None:
        x[:, 0] = y
    if theta is not None:
        x[:, 2] = theta
    return t, x, (np.zeros(n) if u is None else np.asarray(u, dtype=float))


def test_metrics_constant_force():
    # u = c held over T = 1 s: effort = c² T, u_max = c, chattering 0.
    t, x, u = hand(u=np.full(101, 3.0))
    m = metrics.compute(t, x, u, yd=2.0, dt=0.01)
    assert m["effort"] == pytest.approx(9.0 * 1.0, rel=1e-12)  # left Riemann sum of a constant: exact up to rounding
    assert m["u_max"] == 3.0
    assert m["chattering"] == 0.0
    assert m["diverged"] is False and m["t_fail"] is None


def test_metrics_chattering_of_alternating_force():
    # u = ±1 alternating: 99 jumps of 2 between the 100 applied values, over 1 s.
    t, x, u = hand(u=[(-1.0) ** k for k in range(101)])
    m = metrics.compute(t, x, u, yd=2.0, dt=0.01)
    assert m["chattering"] == pytest.approx(2.0 * 99 / 1.0, rel=1e-12)
    assert m["effort"] == pytest.approx(1.0, rel=1e-12)


def test_metrics_errors_and_integrals():
    # y = 1 (error 1 from yd = 2), theta = -0.5 throughout, 1 s: left Riemann sums over 100 steps.
    t, x, u = hand(y=np.full(101, 1.0), theta=np.full(101, -0.5))
    m = metrics.compute(t, x, u, yd=2.0, dt=0.01)
    assert m["y_err_final"] == 1.0 and m["y_err_late_max"] == 1.0 and m["theta_max"] == 0.5
    assert m["iae_y"] == pytest.approx(1.0, rel=1e-12) and m["ise_y"] == pytest.approx(1.0, rel=1e-12)
    assert m["iae_theta"] == pytest.approx(0.5, rel=1e-12) and m["ise_theta"] == pytest.approx(0.25, rel=1e-12)
    assert m["settling_time_y"] is None  # never inside the band


def test_metrics_late_max_looks_at_the_second_half_only():
    y = np.full(101, 2.0)
    y[10] = 0.0   # large error early (t = 0.1)
    y[70] = 2.3   # small error late (t = 0.7)
    t, x, u = hand(y=y)
    m = metrics.compute(t, x, u, yd=2.0, dt=0.01)
    assert m["y_err_late_max"] == pytest.approx(0.3, rel=1e-12)
    assert m["y_err_final"] == 0.0


def test_settling_time_definition():
    # First time after which |y - yd| stays within 2 % of |yd| (4 cm for yd = 2) to the end.
    assert SETTLING_BAND == 0.02
    y = np.zeros(101)
    y[30:] = 2.0
    t, x, u = hand(y=y)
    assert metrics.compute(t, x, u, yd=2.0, dt=0.01)["settling_time_y"] == pytest.approx(0.30, abs=1e-12)
    y[50] = 1.9  # leaves the band once at t = 0.5: settles only at the next sample
    assert metrics.compute(*hand(y=y), yd=2.0, dt=0.01)["settling_time_y"] == pytest.approx(0.51, abs=1e-12)
    y[50] = 1.97  # 3 cm: inside the band, does not count
    assert metrics.compute(*hand(y=y), yd=2.0, dt=0.01)["settling_time_y"] == pytest.approx(0.30, abs=1e-12)
    y[100] = 1.9  # outside at the very end: not settled
    assert metrics.compute(*hand(y=y), yd=2.0, dt=0.01)["settling_time_y"] is None
    # Always inside: settled at t[0].
    assert metrics.compute(*hand(y=np.full(101, 2.01)), yd=2.0, dt=0.01)["settling_time_y"] == 0.0
    # yd = 0: the band is 2 cm absolute.
    assert metrics.compute(*hand(y=np.full(101, 0.015)), yd=0.0, dt=0.01)["settling_time_y"] == 0.0
    assert metrics.compute(*hand(y=np.full(101, 0.025)), yd=0.0, dt=0.01)["settling_time_y"] is None


def test_metrics_of_a_diverged_trajectory_use_the_finite_prefix():
    y = np.full(101, 2.0)
    t, x, u = hand(y=y, u=np.full(101, 2.0))
    x[60:] = np.nan
    u[60:] = np.nan
    m = metrics.compute(t, x, u, yd=2.0, dt=0.01, diverged=True, t_fail=0.6)
    assert m["diverged"] is True and m["t_fail"] == 0.6
    assert m["settling_time_y"] is None  # a diverged run never settled
    # 60 finite rows, 59 applied forces of 2 N: 4 N² × 0.59 s.
    assert m["effort"] == pytest.approx(4.0 * 0.59, rel=1e-12)
    assert all(v is None or isinstance(v, (bool, float)) for v in m.values())
