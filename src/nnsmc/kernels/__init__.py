"""The compiled core: every plant step, law, disturbance term and streaming metric, written once.

Each piece is a numba function, driven alike by a single run and a sweep, in a module by meaning:

* :mod:`~nnsmc.kernels.dynamics`: each system's terms (eq. 2-3 for the cart-pole, docs/systems/ for
  the others) and the equivalent control of the hierarchical surface (eq. 8);
* :mod:`~nnsmc.kernels.disturbance`: the scenario's accelerations (eq. 14), which the analytic RK4
  and MuJoCo's disturbance callback (:mod:`nnsmc.plants.mujoco_disturbance`) both add at every stage;
* :mod:`~nnsmc.kernels.analytic`: the RK4 step of any number of trials; ``nnsmc run``'s analytic
  plant is its one-trial case (:mod:`nnsmc.plants.analytic`);
* :mod:`~nnsmc.kernels.laws`: each control law as a function of one trial, inlined into a batch
  driver (:func:`law`, a sweep) and a one-trial entry (``smc_one`` ..., :func:`law_one`: the
  controllers of ``nnsmc run``), so a sweep trial and its single run compute the same forces; a
  law's parameter vector has named slots (:data:`SMC_P` ...), filled by name (:func:`law_params`);
* :mod:`~nnsmc.kernels.metrics`: the streaming metrics (:func:`confirm`);
* :mod:`~nnsmc.kernels.native`: MuJoCo's C functions called from compiled code
  (:mod:`nnsmc.plants.mujoco_native` says how they are reached);
* :mod:`~nnsmc.kernels.loops`: the compiled closed loops, a sweep's MuJoCo groups
  (:func:`run_steps`) and analytic chunks (:func:`run_batch`), and ``nnsmc run``'s one trial on
  either plant (:func:`run_one`);
* :mod:`~nnsmc.kernels.numeric`: numpy's sign, clip and maximum of one float, and the checks.

The machine code is cached next to these files (later processes load it); :mod:`~nnsmc.kernels.cache`
drops it whenever any of them changes, since numba checks only a kernel's own file.

Looping in compiled code replaced the ~100-150 numpy calls per step that the vectorised sweep
needed (each ~1-2 µs whatever the batch size): per MuJoCo step of 256 trials the work between the
steps fell from 230-310 µs to 60-120 µs of CPU (BENCHMARKS.md, docs/sweeps.md §9).  The arithmetic
is numba's default (strict IEEE, no fast-math, no contraction into FMA); ``sin``, ``cos`` and ``exp``
are libm's.  numpy semantics are kept where they matter for a bad value: ``x / 0`` gives inf or NaN
(``error_model="numpy"``), ``sign(NaN)`` and the clips propagate NaN, so a non-finite force is
caught by the loop.
"""

from __future__ import annotations

from pathlib import Path

from . import cache
from .analytic import (D1, D2_AMP, D2_OMEGA, D2_PHASE, FU1, FU2, INERTIA, KIND, LEVER, ML, MLMLG, MM_INERTIA,
                       MMMLG, MT, N_PLANT_COLS, PUSH_BOB, PUSH_F, PUSH_T0, PUSH_T1, rk4_step)
from .disturbance import equivalent_along, scenario_accel
from .dynamics import (DYN_ACROBOT, DYN_CARTPOLE, DYN_FURUTA, DYN_PENDUBOT, N_PC, PC_KIND, equivalent_control,
                       family_terms, pc_terms, system_terms, terms, terms_sc)
from .laws import (IANSMC_P, LAW_IANSMC, LAW_LQR, LAW_NNSMC, LAW_NONE, LAW_P, LAW_SINE, LAW_SMC, LAW_STSMC, LQR_P,
                   NNSMC_P, SINE_P, SMC_P, STSMC_P, iansmc_one, law, law_one, law_params, lqr_one, nnsmc_one,
                   rbf_scalar, sine_force, smc_one, stsmc_one)
from .loops import BAD_FORCE, RANGE_DONE, STATE_CHECK, TIME_STUCK, WARNED, run_batch, run_one, run_steps
from .metrics import confirm, confirm_rows
from .native import mujoco_prepare, native_call2, native_call4, step_all, time_advanced
from .numeric import JIT, all_finite, clip, maximum, sign, sincos, state_ok

# before any kernel is compiled or loaded (numba reads its cache index only then); under
# NUMBA_DISABLE_JIT the kernels are plain functions and nothing is cached
if getattr(sign, "_cache", None) is not None:
    cache.drop_stale(Path(sign._cache.cache_path), Path(__file__).resolve().parent)
