"""The reproduction's plumbing, and the README's claims table against a fresh reproduction."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from nnsmc.cli import main
from nnsmc.report.reproduce import reproduce
from nnsmc.report.runs import RunSpec, run_matrix

ROOT = Path(__file__).resolve().parents[1]


def test_run_matrix_covers_the_paper():
    specs = run_matrix()
    ids = {s.run_id for s in specs}
    assert len(ids) == len(specs)
    for c in ("smc", "smc-sat", "iansmc", "nnsmc", "lqr", "stsmc"):
        for scen in ("none", "matched", "unmatched"):
            for m in (0.8, 1.2):
                for p in ("analytic", "mujoco"):
                    assert f"{c}-{scen}-m{m:g}-{p}" in ids
    assert any(s.design == "paper" for s in specs)


def test_small_reproduction_writes_every_file(tmp_path):
    specs = [RunSpec(c, p, "matched", 1.2) for c in ("smc-sat", "nnsmc") for p in ("analytic", "mujoco")]
    specs.append(RunSpec("smc-sat", "analytic", "none", 1.2, design="paper"))
    res = reproduce(tmp_path / "r", workers=1, duration=3.0, progress=False, specs=specs, videos=False,
                    robustness=False, sensitivity=0)
    out = tmp_path / "r"
    for name in ("REPORT.md", "claims.json", "metrics.json", "metrics.md", "plant_differences.json"):
        assert (out / name).is_file(), name
    claims = json.loads((out / "claims.json").read_text())
    assert [c["id"] for c in claims] == [1, 2, 3, 4, 5, 6]
    assert all(c["verdict"] in ("holds", "partly", "does not hold") for c in claims)
    report = (out / "REPORT.md").read_text()
    assert "## Claims" in report and "## The printed design" in report
    paper = [r for r in res["records"] if r["design"] == "paper"]
    assert paper and paper[0]["metrics"]["diverged"]
    for f, _ in res["figures"]:
        assert (out / f).is_file(), f


def test_reproduce_refuses_a_non_empty_directory(tmp_path, capsys):
    (tmp_path / "keep.txt").write_text("mine")
    assert main(["reproduce", "--out", str(tmp_path), "--no-video"]) == 2
    assert "--overwrite" in capsys.readouterr().err
    assert (tmp_path / "keep.txt").read_text() == "mine"


@pytest.mark.slow
def test_readme_claims_table_matches_a_fresh_reproduction(tmp_path):
    res = reproduce(tmp_path / "r", progress=False, videos=False, robustness=False)
    readme = (ROOT / "README.md").read_text()
    table = {int(m.group(1)): m.group(2) for m in re.finditer(r"^\| (\d) \| [^|]+\| \*\*([a-z ]+)\*\*", readme, re.M)}
    assert table == {c["id"]: c["verdict"] for c in res["claims"]}
    # every verdict judged again over the family of admissible designs (issue 13 §3), as README says
    for c in res["claims"]:
        s = c["sensitivity"]
        assert s["designs"] >= 32 and sum(s["counts"].values()) == s["designs"]
        assert c["reported"] == ("depends on the design" if s["depends_on_the_design"] else c["verdict"])
        row = next(line for line in readme.splitlines() if line.startswith(f"| {c['id']} |"))
        assert ("depends on the design" in row) == s["depends_on_the_design"], row
        if s["depends_on_the_design"]:
            assert f"deciding: {s['deciding']['parameter']}" in row, row
    for c in res["claims"]:  # ties resolved over the randomised plants of the fair designs
        if c["id"] in (2, 3, 6):
            assert c["numbers"]["resolution_from"].startswith("16 randomised plants"), c["numbers"]
    assert (tmp_path / "r" / "sensitivity.json").is_file() and (tmp_path / "r" / "figures" / "sensitivity.png").is_file()
