"""Property-based tests (hypothesis) for parameter parsing and the model."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from nnsmc.config import parse_sets, resolve
from nnsmc.errors import InputError
from nnsmc.model import CartPoleParams, energy
from nnsmc.systems import derivative
from reference import rk4_step
from nnsmc.params import PLANT_PARAMS, Param, parse_vector

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
positive = st.floats(min_value=1e-3, max_value=1e3, allow_nan=False)
plants = st.builds(CartPoleParams, M=positive, m=positive, L=st.floats(0.05, 5.0), g=st.floats(0.1, 30.0),
                   J=st.floats(0.0, 1.0))
states = st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3), st.floats(-20.0, 20.0), st.floats(-1e3, 1e3))


@given(value=st.one_of(finite, st.just(float("nan")), st.just(float("inf")), st.just(float("-inf"))))
def test_positive_params_accept_exactly_the_finite_positive_numbers(value):
    decl = PLANT_PARAMS["M"]
    if math.isfinite(value) and value > 0:
        assert decl.parse("M", repr(value)) == value
    else:
        with pytest.raises(InputError, match="M = "):
            decl.parse("M", repr(value))


@given(text=st.text(max_size=12))
def test_parsing_arbitrary_text_never_crashes(text):
    for decl in (Param(1.0, "chosen", "x"), Param(1, "chosen", "x", kind="int", check="positive"),
                 Param("a", "chosen", "x", kind="str", choices=("a", "b")), Param(True, "chosen", "x", kind="bool")):
        try:
            decl.parse("p", text)
        except InputError as exc:
            assert "\n" not in str(exc) and "p = " in str(exc)


@given(values=st.lists(finite, min_size=0, max_size=6))
def test_vectors_need_exactly_four_finite_numbers(values):
    text = ",".join(repr(v) for v in values)
    if len(values) == 4 and text:
        assert parse_vector("x0", text, 4) == tuple(values)
    else:
        with pytest.raises(InputError):
            parse_vector("x0", text, 4)


@given(key=st.sampled_from(["M", "m", "L", "g", "c1", "eta", "dt", "duration"]), value=finite)
@settings(max_examples=60, deadline=None)
def test_set_either_resolves_to_the_value_or_names_the_parameter(key, value):
    try:
        cfg = resolve(controller="smc-sat", sets=parse_sets([f"{key}={value!r}"]))
    except InputError as exc:
        assert key in str(exc)
    else:
        got = {**cfg.nominal, **cfg.run, **cfg.gains}[key]
        assert got.value == value and got.source == "user"


@given(p=plants, x=states, u=st.floats(-1e4, 1e4))
def test_finite_inputs_give_finite_derivatives(p, x, u):
    assert all(math.isfinite(v) for v in derivative(p, x, u))


@st.composite
def moderate_plants(draw):
    """Pendulum up to 10x the cart's mass (the paper's ratio is 0.09): beyond that the
    passive dynamics get so fast near upright that a fixed 0.1 ms step is no longer small."""
    M = draw(st.floats(0.1, 100.0))
    return CartPoleParams(M=M, m=draw(st.floats(1e-3, 10.0 * M)), L=draw(st.floats(0.05, 5.0)),
                          g=draw(st.floats(0.1, 30.0)), J=draw(st.floats(0.0, 1.0)))


@given(p=moderate_plants(), th=st.floats(-math.pi, math.pi), thd=st.floats(-3, 3), yd=st.floats(-3, 3))
@settings(max_examples=40, deadline=None)
def test_passive_system_conserves_energy(p, th, thd, yd):
    x = (0.0, yd, th, thd)
    e0 = energy(p, x)
    scale = abs(e0) + p.m * p.lc * p.g + 0.5 * (p.M + p.m) * yd**2 + p.hinge_inertia * thd**2 + 1e-12
    # RK4's relative energy error over a time T is about (w dt)^4 w T; with rates w up
    # to ~100 rad/s in this range, dt = 1e-4 and T = 0.1 s bound it by 1e-7.
    dt = 1e-4
    for k in range(1000):
        x = rk4_step(p, x, 0.0, k * dt, dt)
    assert abs(energy(p, x) - e0) <= 1e-7 * scale


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True), min_size=1, max_size=40))
def test_trajectory_csv_reads_back_every_float_to_the_same_bits(values):
    import numpy as np

    from nnsmc.outputs import format_csv

    data = np.array(values, dtype=float).reshape(-1, 1)
    text = format_csv(("x",), data)
    back = np.array([float(v) for v in text.splitlines()[1:]])
    assert text.splitlines()[0] == "x" and len(back) == len(values)
    assert np.array_equal(back.view(np.int64)[~np.isnan(back)], data[:, 0].view(np.int64)[~np.isnan(data[:, 0])])
    assert np.array_equal(np.isnan(back), np.isnan(data[:, 0]))
    def digits(s: str) -> str:  # the significant digits, whatever the notation
        return s.lstrip("-").split("e")[0].replace(".", "").strip("0")

    for v, s in zip(values, text.splitlines()[1:]):
        if math.isfinite(v):
            assert digits(s) == digits(repr(v))  # shortest: repr's digits ("2" for "2.0", "1e-7" for "1e-07")
