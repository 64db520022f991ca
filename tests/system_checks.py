"""Independent references every family system's tests share (the crane, the Furuta pendulum and,
through :mod:`twolink_checks`, the pendubot and the acrobot):

* :func:`compile_twin`: a system's MJCF compiled with given parameters;
* :func:`rk4_step`: classical RK4 of a system's ``terms_closed`` on Python floats, written here
  (not the package's compiled stepper, which it checks);
* :func:`twin_dynamics_errors`: the twin's mass matrix and accelerations against the analytic
  model, by nnsmc crosscheck's own check.
"""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

import mujoco

MODELS = Path(__file__).resolve().parents[1] / "models"


def compile_twin(system: ModuleType, p: object, dt: float | None = None) -> mujoco.MjModel:
    """``models/<system.MODEL_FILE>`` with ``p`` written in by the system's ``apply_params``."""
    spec = mujoco.MjSpec.from_file(str(MODELS / system.MODEL_FILE))
    system.apply_params(spec, p)
    if dt is not None:
        spec.option.timestep = dt
    return spec.compile()


def derivative(system: ModuleType, k: tuple[float, ...], x: tuple[float, ...], u: float) -> tuple[float, ...]:
    f1, f2, b1, b2 = system.terms_closed(*k, *x)
    return (x[1], f1 + b1 * u, x[3], f2 + b2 * u)


def rk4_step(system: ModuleType, k: tuple[float, ...], x: tuple[float, ...], u: float, dt: float) -> tuple[float, ...]:
    """One classical RK4 step of ``terms_closed`` (constants ``k``) with ``u`` held."""
    h2 = 0.5 * dt
    k1 = derivative(system, k, x, u)
    k2 = derivative(system, k, tuple(x[i] + h2 * k1[i] for i in range(4)), u)
    k3 = derivative(system, k, tuple(x[i] + h2 * k2[i] for i in range(4)), u)
    k4 = derivative(system, k, tuple(x[i] + dt * k3[i] for i in range(4)), u)
    return tuple(x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) for i in range(4))


def twin_dynamics_errors(p: object, n: int = 100, seed: int = 3) -> dict[str, float]:
    """Worst relative error of mj_fullM and qacc against the analytic model: nnsmc crosscheck's own
    check (:func:`nnsmc.crosscheck.dynamics_check`), as ``{"M": ..., "qacc": ...}``."""
    from nnsmc.crosscheck import dynamics_check

    d = dynamics_check(p, n=n, seed=seed)
    return {"M": d["mass_matrix_max_rel_err"], "qacc": d["qacc_max_rel_err"]}


TWIN_TOLERANCE = 1e-9  # the twin's mass matrix and accelerations, relative: nnsmc crosscheck's own bound


def assert_twin_dynamics(p: object, name: str, seed: int = 5) -> None:
    """:func:`twin_dynamics_errors` of 100 random states within :data:`TWIN_TOLERANCE` (printed)."""
    d = twin_dynamics_errors(p, n=100, seed=seed)
    print(f"{name} twin: mass matrix {d['M']:.2e}, accelerations {d['qacc']:.2e}")
    assert d["M"] <= TWIN_TOLERANCE and d["qacc"] <= TWIN_TOLERANCE, d


def assert_params_declared(system: ModuleType, default: object) -> None:
    """The module's ``PARAMS`` are its parameter record's fields, with their defaults, sources and docs."""
    assert list(system.PARAMS) == list(default.as_dict())
    assert all(getattr(default, k) == d.default for k, d in system.PARAMS.items())
    assert all(d.source in ("paper", "chosen") and d.doc for d in system.PARAMS.values())
    assert set(system.MASS_NAMES) <= set(system.PARAMS)


def assert_scaled_masses_only(system: ModuleType, p: object, factor: float) -> None:
    """``p.scaled(factor)`` multiplies the masses (``MASS_NAMES``) and nothing else; a bad factor is refused."""
    import math

    import pytest

    from nnsmc.errors import InputError

    s = p.scaled(factor)
    for k, v in p.as_dict().items():
        assert getattr(s, k) == (v * factor if k in system.MASS_NAMES else v), k
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(InputError, match="mass_scale"):
            p.scaled(bad)


def parts(expr: "sp.Expr") -> "sp.Expr":
    """Sum of the absolute values of the additive terms of ``expr``: the size its value can
    lose to cancellation, the scale of a relative error."""
    import sympy as sp

    return sum((sp.Abs(t) for t in sp.Add.make_args(sp.expand(expr))), sp.Integer(0))


def mp_reference(evaluate, args) -> tuple:
    """``(M, h, |h| parts, E, (f1, f2, b1, b2), scale of each)`` at 40 digits from a derivation's
    ``evaluate(*args) -> (M, h, parts(h), E)`` (sympy lambdified with mpmath), for one actuated
    coordinate and one passive one: ``f = -M^-1 h``, ``b = M^-1 (1, 0)``."""
    import mpmath
    import numpy as np

    with mpmath.workdps(40):
        Mq, h, hp, E = evaluate(*[mpmath.mpf(float(v)) for v in args])
        Mq, h, hp = mpmath.matrix(Mq), mpmath.matrix(h), mpmath.matrix(hp)
        Minv = Mq**-1
        f = Minv * (-h)
        b = Minv * mpmath.matrix([1, 0])
        fscale = mpmath.matrix([[abs(Minv[i, j]) for j in range(2)] for i in range(2)]) * hp
        Mf = np.array([[float(Mq[i, j]) for j in range(2)] for i in range(2)])
        terms = np.array([float(f[0]), float(f[1]), float(b[0]), float(b[1])])
        scale = np.array([float(fscale[0]), float(fscale[1]), abs(float(b[0])), abs(float(b[1]))])
        return Mf, np.array([float(h[0]), float(h[1])]), np.array([float(hp[0]), float(hp[1])]), float(E), terms, scale


def assert_plain_twin(system: ModuleType, model: mujoco.MjModel, actuated: str, passive: str) -> None:
    """An undamped, frictionless RK4 twin at 1 ms with one ungeared, unlimited motor on the joint
    ``actuated`` and the joints at the module's ``QPOS``."""
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4 and model.opt.timestep == 1e-3
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert model.nv == 2 and model.nu == 1
    assert (model.dof_damping == 0).all() and (model.dof_armature == 0).all() and (model.dof_frictionloss == 0).all()
    assert model.actuator_trnid[0, 0] == model.joint(actuated).id and model.actuator_gear[0, 0] == 1.0
    assert not model.actuator_ctrllimited[0]
    assert model.jnt_qposadr[model.joint(actuated).id] == system.QPOS[0]
    assert model.jnt_qposadr[model.joint(passive).id] == system.QPOS[1]
