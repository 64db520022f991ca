"""The MJCF side of the MuJoCo plant: the twin's file, and models compiled from it or from any cart-pole MJCF.

:func:`build_model` compiles ``models/cartpole.xml`` with a run's true parameters,
time step and integrator; :func:`build_foreign_model` compiles another cart-pole
MJCF as it is (identified by :mod:`nnsmc.plants.identify`), with the run's ``dt``,
integrator and ``mass_scale``.  Both can add the unmodelled dynamics: ``rail_friction``
(``frictionloss`` of the slider, Coulomb friction [N]), ``hinge_damping`` (viscous,
[N m s/rad]) and ``end_stops``: two box geoms at the ends of the rail that touch
the cart through explicit contact pairs (``condim`` 1, frictionless), the only
contacts the twin then has.  :class:`nnsmc.plants.mujoco_plant.MujocoPlant` steps them.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from ..errors import InputError, ModelError
from .mujoco_disturbance import N_USERDATA

_LOG = logging.getLogger("nnsmc.mujoco")


def _log_warning(message: str) -> None:
    _LOG.debug("MuJoCo warning: %s", message.strip())


def route_warnings() -> None:
    """Send MuJoCo's warnings to the ``nnsmc.mujoco`` logger (level DEBUG) when nobody else handles them.

    MuJoCo's default prints each warning and appends it to ``MUJOCO_LOG.TXT`` in the working
    directory: a sweep of diverging trials would litter the user's folder.  nnsmc reads every
    warning it acts on from the data's own counters (``mjData.warning``) or through the MuJoCo
    plant's handler, so none is lost.  A handler the user installed first is left alone.
    """
    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(_log_warning)


route_warnings()

MODEL_PATH = Path(__file__).resolve().parents[3] / "models" / "cartpole.xml"
from ..systems.cartpole import POINT_INERTIA  # noqa: E402  (scripts import it from here)


def model_path(system: str = "cartpole") -> Path:
    """Path of the packaged MJCF twin of ``system`` (``models/cartpole.xml`` for the cart-pendulum)."""
    from .. import systems

    path = systems.get(system).model_path
    if path.is_file():
        return path
    raise ModelError(f"the MJCF twin is missing: {path}")


def load_spec(path: str | Path | None = None, system: str = "cartpole") -> mujoco.MjSpec:
    """Parse an MJCF file (or the twin of ``system``) into an editable :class:`mujoco.MjSpec`."""
    path = Path(path) if path is not None else model_path(system)
    if not path.is_file():
        raise ModelError(f"MJCF file not found: {path}")
    try:
        return mujoco.MjSpec.from_file(str(path))
    except Exception as exc:  # MuJoCo raises ValueError with a multi-line message
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ModelError(f"cannot load MJCF {path}: {first}") from None


INTEGRATORS = {"rk4": mujoco.mjtIntegrator.mjINT_RK4, "euler": mujoco.mjtIntegrator.mjINT_EULER}
STOP_NAMES = ("nnsmc_stop_pos", "nnsmc_stop_neg")
STOP_HALF_WIDTH = 0.05  # [m] half-thickness of an end-stop box along the rail
STOP_RGBA = (0.75, 0.25, 0.20, 1.0)


def _check_dt(dt: float) -> None:
    if not (math.isfinite(dt) and dt > 0):
        raise InputError(f"dt = {dt!r} is not allowed: it must be a finite number > 0")


def _check_unmodelled(rail_friction: float | None, hinge_damping: float | None, end_stops: float | None) -> None:
    for name, value, positive in (("rail_friction", rail_friction, False), ("hinge_damping", hinge_damping, False),
                                  ("end_stops", end_stops, True)):
        if value is None:
            continue
        ok = isinstance(value, (int, float)) and math.isfinite(value) and (value > 0 if positive else value >= 0)
        if not ok:
            raise InputError(f"{name} = {value!r} is not allowed: it must be a finite number {'> 0' if positive else '>= 0'}")


def _compile(spec: mujoco.MjSpec, what: str) -> mujoco.MjModel:
    # MjSpec.compile() fails ("Python exception raised") while a Python passive
    # callback is installed, e.g. by a perturbed plant that is being stepped;
    # lift it for the compilation only (single-threaded: nothing steps meanwhile).
    active = mujoco.get_mjcb_passive()
    if active is not None:
        mujoco.set_mjcb_passive(None)
    try:
        return spec.compile()
    except Exception as exc:
        raise ModelError(f"cannot compile {what}: {str(exc).strip().splitlines()[0]}") from None
    finally:
        if active is not None:
            mujoco.set_mjcb_passive(active)


def _spec_joint(spec: mujoco.MjSpec, name: str | None, jtype: mujoco.mjtJoint, what: str) -> Any:
    """The joint of ``spec`` called ``name`` (or its only joint of type ``jtype``)."""
    found = [j for j in spec.joints if j.type == jtype and (name is None or j.name == name)]
    if len(found) != 1:
        label = f"named {name!r}" if name is not None else "in the model"
        raise ModelError(f"expected exactly one {what} joint {label}, found {len(found)}")
    return found[0]


def _cart_geoms(spec: mujoco.MjSpec, slider: Any, hinge: Any) -> list[Any]:
    """Geoms that move with the slider but not with the hinge (named, so that pairs can refer to them).

    Told apart by name: the Python objects MjSpec hands out are fresh wrappers, whose ``id()``
    can repeat once one is freed (comparing ids once picked the pole's geoms as the cart's)."""
    every = list(slider.parent.find_all(mujoco.mjtObj.mjOBJ_GEOM))
    for i, g in enumerate(every):
        if not g.name:
            g.name = f"nnsmc_cart_geom_{i}"
    pole = {g.name for g in hinge.parent.find_all(mujoco.mjtObj.mjOBJ_GEOM)}
    geoms = [g for g in every if g.name not in pole]
    if not geoms:
        raise ModelError("end_stops: the cart (the slider's body) has no geom that could touch a stop")
    return geoms


def _apply_unmodelled(spec: mujoco.MjSpec, slider_name: str | None, hinge_name: str | None,
                      rail_friction: float | None, hinge_damping: float | None, end_stops: float | None,
                      what: str) -> None:
    """Write rail friction, hinge damping and end stops into ``spec`` (each only when not ``None``)."""
    _check_unmodelled(rail_friction, hinge_damping, end_stops)
    slider = _spec_joint(spec, slider_name, mujoco.mjtJoint.mjJNT_SLIDE, "slide")
    hinge = _spec_joint(spec, hinge_name, mujoco.mjtJoint.mjJNT_HINGE, "hinge")
    if rail_friction is not None:
        slider.frictionloss = float(rail_friction)
    if hinge_damping is not None:
        damping = list(hinge.damping)  # MuJoCo 4: [linear, polynomial terms]; the linear one is replaced
        damping[0] = float(hinge_damping)
        hinge.damping = damping
    if end_stops is None:
        return
    geoms = _cart_geoms(spec, slider, hinge)
    # Measure the cart along the slider axis on a compiled copy at qpos0.
    model = _compile(spec, what)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, slider.name) if slider.name else None
    if jid is None or jid < 0:
        jid = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE][0]
    axis = np.array(data.xaxis[jid], dtype=float)
    axis /= np.linalg.norm(axis)
    hid = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE
           and (not hinge.name or model.joint(j).name == hinge.name)][0]
    side = np.array(data.xaxis[hid], dtype=float)
    side -= (side @ axis) * axis
    side /= np.linalg.norm(side)
    third = np.cross(axis, side)
    frame = np.stack([axis, side, third], axis=1)  # columns: the stop box's x, y, z in the world
    q0 = float(model.qpos0[model.jnt_qposadr[jid]])
    lo, hi = math.inf, -math.inf
    centre = np.zeros(3)
    half_t = np.zeros(2)
    for g in geoms:
        gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, g.name)
        R = np.array(data.geom_xmat[gid]).reshape(3, 3)
        c = np.array(data.geom_xpos[gid]) + R @ model.geom_aabb[gid, :3]
        h = np.abs(frame.T @ R) @ model.geom_aabb[gid, 3:]  # half extents along (axis, side, third)
        lo, hi = min(lo, c @ axis - h[0] - q0), max(hi, c @ axis + h[0] - q0)
        centre += c - (c @ axis) * axis
        half_t = np.maximum(half_t, h[1:])
    centre /= len(geoms)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, frame.ravel())
    size = [STOP_HALF_WIDTH, float(half_t[0]) + 0.03, float(half_t[1]) + 0.03]
    for name, along in ((STOP_NAMES[0], end_stops + hi + STOP_HALF_WIDTH), (STOP_NAMES[1], -end_stops + lo - STOP_HALF_WIDTH)):
        spec.worldbody.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=size, pos=list(centre + along * axis),
                                quat=list(quat), contype=0, conaffinity=0, rgba=list(STOP_RGBA), mass=0.0)
        for g in geoms:
            spec.add_pair(geomname1=g.name, geomname2=name, condim=1)
    spec.option.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_CONTACT)


def build_model(params: Any, dt: float = 0.001, yd: float = 2.0, path: str | Path | None = None,
                integrator: str = "rk4", *, rail_friction: float | None = None, hinge_damping: float | None = None,
                end_stops: float | None = None, parsed: mujoco.MjSpec | None = None) -> mujoco.MjModel:
    """Compile the twin of ``params``' system with its physical parameters (and optional unmodelled dynamics).

    The parameters are written into the :class:`mujoco.MjSpec` (the system's ``apply_params``) and the model is
    recompiled: writing ``model.body_mass`` alone can be silently ignored by
    derived quantities (a MuJoCo pitfall we met).  ``rail_friction`` [N], ``hinge_damping``
    [N m s/rad] and ``end_stops`` [m] are off (``None``) by default.  ``parsed``:
    the file at ``path`` already parsed (:func:`load_spec`, or a copy of it), edited
    here in place instead of parsing the file again (for many models).
    """
    from .. import systems

    _check_dt(dt)
    system = systems.of(params)
    spec = parsed if parsed is not None else load_spec(path, system.name)
    system.apply_params(spec, params)
    spec.option.timestep = dt
    if integrator not in INTEGRATORS:
        raise InputError(f"unknown integrator {integrator!r}; known: {', '.join(INTEGRATORS)}")
    spec.option.integrator = INTEGRATORS[integrator]
    for name in ("target", "target_post"):
        site = spec.site(name)
        if site is not None:
            site.pos = [yd, site.pos[1], site.pos[2]]
    if rail_friction is not None or hinge_damping is not None or end_stops is not None:
        if not system.on_rail:
            raise InputError(f"rail_friction, hinge_damping and end_stops are defined for a cart on a rail; "
                             f"the {system.name} has none")
        _apply_unmodelled(spec, "slider", "hinge", rail_friction, hinge_damping, end_stops, "the MJCF twin")
    spec.nuserdata = max(spec.nuserdata, N_USERDATA)  # the disturbances' parameters (mujoco_disturbance)
    return _compile(spec, "the MJCF twin")


def build_foreign_model(path: str | Path, dt: float = 0.001, integrator: str = "rk4", mass_scale: float = 1.0, *,
                        slider: str | None = None, hinge: str | None = None, actuator: str | None = None,
                        rail_friction: float | None = None, hinge_damping: float | None = None,
                        end_stops: float | None = None, system: str = "cartpole") -> tuple[mujoco.MjModel, Any]:
    """Compile any cart-pole MJCF (or any MJCF of the ``system``'s kind) for the MuJoCo plant and identify it.

    The file's time step and integrator are replaced by ``dt`` and
    ``integrator``; ``mass_scale`` multiplies every body's mass and inertia and
    the armature of both joints (then ``mj_setConst`` recomputes the derived
    constants), so that the compiled model is the identified plant times
    ``mass_scale`` exactly.  Unmodelled dynamics as in :func:`build_model`.

    Returns
    -------
    model : mujoco.MjModel
    identification : nnsmc.plants.identify.Identification or nnsmc.plants.identify_family.FamilyIdentification
        Of the compiled model (mass error included): addresses, signs, equilibrium offsets, actuator.
    """
    from .. import systems
    from .identify_family import identify_for_run

    _check_dt(dt)
    if integrator not in INTEGRATORS:
        raise InputError(f"unknown integrator {integrator!r}; known: {', '.join(INTEGRATORS)}")
    if not (isinstance(mass_scale, (int, float)) and math.isfinite(mass_scale) and mass_scale > 0):
        raise InputError(f"mass_scale = {mass_scale!r} is not allowed: it must be a finite number > 0")
    spec = load_spec(path)
    spec.option.timestep = dt
    spec.option.integrator = INTEGRATORS[integrator]
    spec.nuserdata = max(spec.nuserdata, N_USERDATA)  # the disturbances' parameters (mujoco_disturbance)
    if rail_friction is not None or hinge_damping is not None or end_stops is not None:
        if not systems.get(system).on_rail:
            raise InputError(f"rail_friction, hinge_damping and end_stops are defined for a cart on a rail; "
                             f"the {system} has none")
        _apply_unmodelled(spec, slider, hinge, rail_friction, hinge_damping, end_stops, f"MJCF {path}")
    model = _compile(spec, f"MJCF {path}")
    if mass_scale != 1.0:
        model.body_mass[1:] *= mass_scale
        model.body_inertia[1:] *= mass_scale
        model.dof_armature[:] *= mass_scale
        mujoco.mj_setConst(model, mujoco.MjData(model))  # derived constants (subtree masses, invweight0)
    return model, identify_for_run(model, system, slider, hinge, actuator)


def full_mass_matrix(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """Dense mass matrix at ``data``'s current position (after ``mj_forward``)."""
    out = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, out)
    return out
