"""Sampling of the sweep's distributions, in every tail (issue 16: the truncated normal)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from nnsmc.sweep.distributions import parse_short, truncated_normal

TAILS = [  # (mean, std, low, high): the body, both near tails, both far tails, beyond the CDF's range
    (0.0, 1.0, -0.3, 0.3), (0.0, 1.0, 2.0, 3.0), (0.0, 1.0, -3.0, -2.0), (0.0, 1.0, 9.0, 10.0),
    (0.0, 1.0, -10.0, -9.0), (1.0, 0.5, 11.0, 12.0), (0.0, 1.0, 40.0, 41.0), (0.0, 1.0, -41.0, -40.0),
    (0.0, 1.0, 9.0, 1e300), (0.0, 1.0, -1e300, -9.0),
]


@pytest.mark.parametrize("mean, std, lo, hi", TAILS)
def test_truncated_normal_follows_the_exact_distribution_in_every_tail(mean, std, lo, hi):
    d = parse_short("x", f"normal:{mean},{std},{lo},{hi}")
    rng = np.random.default_rng(20261216)
    v = np.array([d.draw(rng) for _ in range(800)])
    a, b = (lo - mean) / std, (hi - mean) / std
    exact = stats.truncnorm(a, b, loc=mean, scale=std)
    assert lo <= v.min() and v.max() <= hi
    assert len(np.unique(v)) > 780  # not a constant (the old far-tail bug gave `high` every time)
    assert stats.kstest(v, exact.cdf).pvalue > 1e-3
    for q in (0.1, 0.5, 0.9):
        assert abs(np.quantile(v, q) - exact.ppf(q)) < 0.05 * std + 0.1 * (exact.ppf(0.95) - exact.ppf(0.05))


def test_the_issues_example_draws_near_nine_not_ten():
    d = parse_short("theta0", "normal:0,1,9,10")
    v = [d.draw(np.random.default_rng(i)) for i in range(200)]
    assert 9.0 <= min(v) and max(v) < 9.8 and 9.03 < float(np.median(v)) < 9.13  # median 9.0758


def test_intervals_that_reach_the_mean_keep_their_draws():
    # the inverse CDF of numpy's uniform(Phi(a), Phi(b)): the same bits as before the fix
    from scipy.special import ndtr, ndtri

    rng1, rng2 = np.random.default_rng(3), np.random.default_rng(3)
    for _ in range(200):
        old = 0.1 + 0.2 * float(ndtri(rng1.uniform(ndtr((-0.3 - 0.1) / 0.2), ndtr((0.4 - 0.1) / 0.2))))
        assert truncated_normal(0.1, 0.2, -0.3, 0.4, float(rng2.random())) == min(max(old, -0.3), 0.4)


def test_a_huge_grid_stays_symbolic_and_gives_linspace_values(run_cli, tmp_path):
    from nnsmc.sweep.distributions import GRID_INLINE, parse_dist

    d = parse_dist("M", {"dist": "grid", "low": 16.0, "high": 24.0, "num": 10**12})
    assert d.symbolic and d.as_data() == {"dist": "grid", "low": 16.0, "high": 24.0, "num": 10**12}
    assert len(d.values) == 10**12 and d.values[10**12 - 1] == 24.0 and d.support() == (16.0, 24.0)
    ref = np.linspace(-3.3, 7.7, 12345)
    small = parse_dist("x", {"dist": "grid", "low": -3.3, "high": 7.7, "num": 12345})
    assert small.symbolic and all(small.values[j] == ref[j] for j in range(0, 12345, 7))
    inline = parse_dist("x", {"dist": "grid", "low": 0.0, "high": 1.0, "num": GRID_INLINE})
    assert not inline.symbolic and inline.values == tuple(np.linspace(0.0, 1.0, GRID_INLINE))  # digest unchanged
    spec = tmp_path / "g.toml"
    spec.write_text('n = 3\ncontrollers = ["smc-sat"]\nduration = 0.1\n[randomize]\n'
                    'M = { dist = "grid", low = 16.0, high = 24.0, num = 1000000000 }\n')
    status, _, err = run_cli("sweep", "--spec", spec, "--no-progress", "--out", tmp_path / "sw")
    assert status == 0, err
    assert (tmp_path / "sw" / "manifest.json").stat().st_size < 5000  # was 6.5 GB after 20 s
