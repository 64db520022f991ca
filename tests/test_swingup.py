"""Swing-up from hanging (nnsmc.controllers.swingup): the energy law, the hand-over and the must-show claim."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import nnsmc
from nnsmc.controllers import REGISTRY, Controller
from nnsmc.controllers.swingup import UPRIGHT_TOL, SwingUp, wrap
from nnsmc.errors import InputError
from nnsmc.model import CartPoleParams


def _run(plant="analytic", catch="iansmc", **sets):
    cfg = nnsmc.resolve(plant=plant, controller="swingup", sets={"catch": catch, **{k: str(v) for k, v in sets.items()}})
    return nnsmc.run(cfg)


@pytest.mark.parametrize("plant", ["analytic", "mujoco"])
def test_iansmc_catches_the_swing_up_and_holds_upright_within_20_s_on_the_rail(plant):
    """The issue's must-show: from θ = π to |θ| ≤ 0.05 rad, held to the end of 20 s, |y| ≤ rail = 3 m.
    Measured (mass scale 1): hand-over at 2.44 s, |θ| ≤ 0.05 from 3.79 s on, max |y| 2.002 m."""
    res = _run(plant)
    m = res.metrics
    cfg = res.config
    assert cfg.run["x0"].value == (0.0, 0.0, math.pi, 0.0) and cfg.run["rail"].value == 3.0
    assert cfg.run["duration"].value == 20.0
    assert not m["diverged"], res.reason
    assert m["t_catch"] is not None and m["t_upright"] is not None
    assert m["t_upright"] <= 10.0  # so |θ| ≤ 0.05 is held for the last 10 s at least
    thw = np.remainder(res.x[:, 2] + np.pi, 2 * np.pi) - np.pi
    assert np.all(np.abs(thw[res.t >= m["t_upright"]]) <= UPRIGHT_TOL)
    assert np.max(np.abs(res.x[:, 0])) <= 3.0
    assert abs(res.x[-1, 0] - 2.0) <= 0.01  # the caught controller stabilises at yd


def test_both_plants_agree_on_the_swing_up():
    a, b = _run("analytic"), _run("mujoco")
    assert a.metrics["t_catch"] == b.metrics["t_catch"]
    # The twin matches the analytic model to ~1e-10 even through the swing (measured 1.4e-10).
    assert np.max(np.abs(a.x - b.x)) < 1e-8


def test_energy_never_falls_while_swinging_without_the_cart_spring():
    """dE/dt = −m l a θ̇ cos θ ≥ 0 for a = a_max sgn(θ̇ cos θ) sat(k E/mgl) while E < 0
    (nominal = true plant, k_y = k_v = 0).  The force held over a 1 ms step leaves a
    decrease of at most 4.8e-7 m g l per step (measured)."""
    cfg = nnsmc.resolve(controller="swingup", sets={"k_y": "0", "k_v": "0", "duration": "6"})
    res = nnsmc.run(cfg)
    e = res.column("energy")
    swing = res.column("handed_over") == 0.0
    p = cfg.nominal_params()
    mgl = p.m * p.g * p.lc
    de = np.diff(e[swing]) / mgl
    assert de.min() > -2e-6, de.min()
    assert e[0] == pytest.approx(-2 * mgl, rel=1e-12)  # hanging at rest


def test_hand_over_happens_once_by_the_documented_rule():
    res = _run("analytic")
    h = res.column("handed_over")
    k = int(np.argmax(h))
    assert np.all(h[:k] == 0.0) and np.all(h[k:] == 1.0)  # once, no return to swinging
    assert res.t[k] == res.metrics["t_catch"]
    p = res.config.nominal_params()
    mgl = p.m * p.g * p.lc
    assert abs(wrap(res.x[k, 2])) < 0.3 and abs(res.column("energy")[k]) < 0.1 * mgl
    assert abs(wrap(res.x[k - 1, 2])) >= 0.3 or abs(res.column("energy")[k - 1]) >= 0.1 * mgl
    assert np.isnan(res.column("S")[k - 1]) and np.isfinite(res.column("S")[k])  # iansmc's signals from then on


class _Probe(Controller):
    """A stabilising 'controller' that records what it is given (a hand-over probe)."""

    name = "test-probe"
    calls: list = []
    resets = 0

    def reset(self) -> None:
        type(self).resets += 1

    def __call__(self, t, x):
        type(self).calls.append(tuple(x))
        return 0.0


def test_caught_controller_is_reset_and_sees_theta_wrapped(monkeypatch):
    monkeypatch.setitem(REGISTRY, _Probe.name, _Probe)
    _Probe.calls, _Probe.resets = [], 0
    probe = _Probe({}, CartPoleParams(), 0.001, 2.0)  # injected, as nnsmc.runner.make_controller does
    ctrl = SwingUp({**{k: v.default for k, v in SwingUp.PARAMS.items()}, "catch": _Probe.name},
                   CartPoleParams(), 0.001, 2.0, catch=probe)
    ctrl.reset()
    resets = _Probe.resets
    ctrl(0.0, (0.0, 0.0, math.pi, 0.0))  # swinging: the probe is not called
    assert _Probe.calls == []
    x = (1.9, 0.1, 2 * math.pi + 0.1, -0.2)  # upright, one turn further: θ wraps to 0.1
    ctrl(1.0, x)
    assert ctrl.handed_over and ctrl.t_catch == 1.0 and _Probe.resets == resets + 1
    assert _Probe.calls[-1] == pytest.approx((1.9, 0.1, 0.1, -0.2), abs=1e-12)
    ctrl(1.001, (1.9, 0.1, 2 * math.pi + 0.5, -0.2))  # beyond the catch angle: still the probe
    assert len(_Probe.calls) == 2


def test_wrap_is_into_minus_pi_pi():
    assert wrap(math.pi) == math.pi and wrap(-math.pi) == math.pi
    assert wrap(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap(0.1 + 4 * math.pi) == pytest.approx(0.1)


def test_no_hand_over_fails_the_run_with_a_reason():
    res = _run("analytic", catch="lqr", duration=1)
    assert res.metrics["diverged"] and res.metrics["t_catch"] is None
    assert "no hand-over" in res.reason and res.metrics["reason"] == res.reason
    assert res.metrics["t_fail"] == 1.0


def test_leaving_the_rail_fails_the_run():
    res = _run("analytic", rail=0.1)
    assert res.metrics["diverged"] and "left the rail" in res.reason


def test_catch_must_be_a_stabilising_controller():
    for bad in ("sine", "swingup"):
        cfg = nnsmc.resolve(controller="swingup", sets={"catch": bad})
        with pytest.raises(InputError, match="stabilising"):
            nnsmc.run(cfg)
    with pytest.raises(InputError, match="unknown controller"):
        nnsmc.run(nnsmc.resolve(controller="swingup", sets={"catch": "bogus"}))


def test_cli_catch_flag(tmp_path, run_cli, one_line_error):
    out = tmp_path / "run"
    status, stdout, _ = run_cli("run", "--controller", "swingup", "--catch", "smc-sat", "--duration", "6", "--out", out)
    assert status == 0, stdout
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["controller_params"]["catch"] == {"value": "smc-sat", "source": "user"}
    assert cfg["run"]["rail"] == {"value": 3.0, "source": "chosen"}
    assert cfg["run"]["x0"]["value"] == [0.0, 0.0, math.pi, 0.0]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["t_catch"] is not None and metrics["t_upright"] is not None
    one_line_error(*run_cli("run", "--controller", "lqr", "--catch", "iansmc", "--out", tmp_path / "x"))
    bad = tmp_path / "bad"
    one_line_error(*run_cli("run", "--controller", "swingup", "--catch", "sine", "--out", bad))
    assert not bad.exists()  # refused before the output directory is made


def test_swingup_section_plumbing(tmp_path, monkeypatch):
    """The report section with one catching controller and no video (the real one: 12 runs and a video)."""
    from nnsmc.report import compare
    from nnsmc.report import swingup as section
    from nnsmc.errors import RenderError

    monkeypatch.setattr(section, "CATCHERS", ("iansmc",))

    def no_video(*args, **kwargs):
        raise RenderError("skipped")

    monkeypatch.setattr(compare, "compare_video", no_video)
    md, made = section.swingup_section(tmp_path, workers=1)
    assert "| iansmc | analytic |" in md and "| iansmc | mujoco |" in md and "holds" in md
    assert "No video: skipped" in md
    assert made == [("figures/swingup.png", made[0][1])] and (tmp_path / "figures" / "swingup.png").is_file()
    assert (tmp_path / "runs" / "swingup-iansmc-m1.2-mujoco" / "trajectory.csv").is_file()


def test_swingup_section_renders_nothing_when_videos_are_off(tmp_path, monkeypatch):
    """``reproduce --no-video`` rendered the swing-up video anyway (issue 16)."""
    from nnsmc.report import compare
    from nnsmc.report import swingup as section

    monkeypatch.setattr(section, "CATCHERS", ("iansmc",))

    def must_not_render(*args, **kwargs):
        raise AssertionError("a video was rendered with videos off")

    monkeypatch.setattr(compare, "compare_video", must_not_render)
    md, made = section.swingup_section(tmp_path, workers=1, videos=False)
    assert "No video: videos are off" in md and not (tmp_path / "videos").exists()
    assert [f for f, _ in made] == ["figures/swingup.png"]
