"""The compiled core's disk cache is dropped when any of its files changes (nnsmc.kernels.cache).

numba checks a cached kernel against its own file only: a law cached in ``laws.py`` holds the
dynamics of ``dynamics.py`` compiled inside it.  These tests copy the kernel package to a
temporary folder (it imports nothing of nnsmc outside itself), run it in fresh processes, edit
one file, and check that the kernel of another file computes the new arithmetic.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import nnsmc.kernels

KERNELS = Path(nnsmc.kernels.__file__).resolve().parent

# smc_one (laws.py) calls equivalent_control and terms_sc (dynamics.py) inside its machine code
PROBE = """
import sys, numpy as np
sys.path.insert(0, sys.argv[1])
import kernels
u = kernels.smc_one(np.array([1.0, 2.0, 1.0, 1.0, 0.0]), np.array([0.5, 0.1, 2.0, 9.0, 20.0, 0.0]),
                    0.1, 0.0, 0.1, 0.0, -1.0, 0.05, False, 100.0)[0]
print(repr(u))
"""


def _probe(root: Path) -> float:
    out = subprocess.run([sys.executable, "-c", PROBE, str(root)], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return float(out.stdout.strip())


@pytest.fixture
def package(tmp_path: Path) -> Path:
    shutil.copytree(KERNELS, tmp_path / "kernels", ignore=shutil.ignore_patterns("__pycache__"))
    return tmp_path


def test_a_kernel_is_recompiled_when_a_file_it_calls_into_changes(package: Path) -> None:
    before = _probe(package)
    cached = sorted((package / "kernels" / "__pycache__").glob("laws.smc_one-*.nbi"))
    assert cached, "the first process cached smc_one"
    dynamics = package / "kernels" / "dynamics.py"
    text = dynamics.read_text()
    edit = "    return f1, f2, inertia / det, mlc / det"
    assert text.count(edit) == 1
    dynamics.write_text(text.replace(edit, "    return f1 + 1.0, f2, inertia / det, mlc / det"))
    after = _probe(package)
    # ueq = -(a1 (c1 v + f1) + a2 (...)) / g_S: f1 + 1 moves u by -a1 / g_S, not zero
    assert after != before
    fresh = package / "fresh"
    shutil.copytree(package / "kernels", fresh / "kernels", ignore=shutil.ignore_patterns("__pycache__"))
    assert after == _probe(fresh), "the recompiled kernel is the edited source's, as a cold cache gives"


def test_an_unchanged_package_loads_its_cache_and_keeps_its_files(package: Path) -> None:
    first = _probe(package)
    cache = package / "kernels" / "__pycache__"
    files = {f.name: f.stat().st_mtime_ns for f in cache.iterdir() if f.suffix in (".nbi", ".nbc")}
    assert files and (cache / nnsmc.kernels.cache.STAMP).read_text() == nnsmc.kernels.cache.sources_digest(
        package / "kernels")
    assert _probe(package) == first
    assert {f.name: f.stat().st_mtime_ns for f in cache.iterdir() if f.suffix in (".nbi", ".nbc")} == files


def test_the_package_imports_with_numbas_jit_disabled() -> None:
    # NUMBA_DISABLE_JIT=1 (coverage, debugging) makes every kernel a plain function: nothing is cached,
    # and the guard is skipped instead of failing the import
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    code = "import nnsmc.kernels as k; print(k.sign(-2.0), k.clip(3.0, -1.0, 1.0))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["-1.0", "1.0"]
