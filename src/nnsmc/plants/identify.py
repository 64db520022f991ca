"""Identify the cart-pendulum parameters of any MJCF cart-pole.

Given a model with one slide joint (the cart), one hinge (the pole) whose body
descends from the cart's, and a motor on the slider, :func:`identify` (from a
path) or :func:`identify_model` (from a compiled :class:`mujoco.MjModel`, e.g.
dm_control's ``physics.model``) returns the :class:`CartPoleParams` of
``nnsmc.model`` together with everything needed to drive the model in nnsmc's
convention:

* ``M``: every mass that moves with the slider but not with the hinge (plus the
  slider's armature, which adds to the same diagonal entry of the mass matrix);
* ``m``: the hinge body's subtree mass;
* ``l``: distance from the hinge axis to the subtree's centre of mass;
* ``J``: the subtree's inertia about its centre of mass around the hinge axis
  (plus the hinge's armature);
* ``L``: the equivalent simple-pendulum length ``(J + m l²)/(m l)`` (a
  distributed pole has no bob; ``L`` only enters designs written for the
  paper's point mass, such as its printed ``alpha1 = 2/L²``);
* the hinge sign (``+1`` if increasing the hinge's ``qpos`` tilts the upright
  pole towards the slider's ``+`` direction) and the hinge ``qpos`` at which the
  pole is upright, so that ``theta = sign · (q - q_upright)``;
* the actuator's force per unit ``ctrl`` (gear × gain), its ``ctrlrange`` and
  the force limit this implies, gravity, and the joints' damping, armature and
  range (damping and range are reported only: the analytic model has neither).

Everything is read from the compiled model's bodies (masses, inertias, frames
at ``qpos0``), not from MuJoCo's mass matrix.  The mass matrix then checks it:
``mujoco.mj_fullM`` at a few angles must equal ``nnsmc.model.mass_matrix`` of
the identified parameters, with the off-diagonal entry multiplied by the hinge
sign (``T M_theta T`` with ``T = diag(1, sign)``).  A model that is not a
planar cart-pole (slider not horizontal, hinge axis not perpendicular to the
plane of motion, extra degrees of freedom) is refused with a
:class:`~nnsmc.errors.ModelError`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Sequence

import mujoco
import numpy as np

from ..errors import ModelError
from ..model import CartPoleParams, State, mass_matrix

# Geometry must be planar to this tolerance (cosines of the angles between axes).
PLANAR_TOL = 1e-6
# mj_fullM must match eq. 1's mass matrix to this relative error.
MASS_MATRIX_TOL = 1e-8
CHECK_ANGLES = (0.0, 0.3, -0.7, 1.2, math.pi / 2, 2.5)


class ControlMap:
    """What both identification records share (this one and
    :class:`nnsmc.plants.identify_family.FamilyIdentification`): the actuator's ``ctrl`` for an input."""

    force_per_ctrl: float
    ctrlrange: tuple[float, float] | None

    def ctrl(self, u: float) -> float:
        """The ``ctrl`` value that applies the input ``u`` along ``x1`` (a force [N] or a torque [N m]),
        clipped to ``ctrlrange``."""
        a = u / self.force_per_ctrl
        if self.ctrlrange is not None:
            a = min(max(a, self.ctrlrange[0]), self.ctrlrange[1])
        return a


@dataclass(frozen=True)
class Identification(ControlMap):
    """What :func:`identify_model` found.

    Attributes
    ----------
    params : CartPoleParams
        The nominal model for nnsmc's controllers (armatures included).
    slider, hinge, actuator : str
        Names of the slide joint, the hinge and the motor (``""`` if unnamed).
    slider_qpos, hinge_qpos, slider_dof, hinge_dof : int
        Addresses in ``qpos`` and ``qvel``.
    actuator_id : int
        Index of the motor in ``ctrl``.
    cart_mass : float
        Sum of the masses moving with the slider but not the hinge [kg].
    pole_mass : float
        Mass of the hinge body's subtree [kg].
    com_distance : float
        Hinge axis to the pole's centre of mass [m].
    pole_inertia : float
        Pole inertia about its centre of mass around the hinge axis [kg m²].
    hinge_sign : int
        ``+1`` if increasing the hinge's qpos tilts the upright pole towards
        ``+slider``, else ``-1``.
    upright_qpos : float
        Hinge qpos at which the pole's centre of mass is straight above the hinge [rad].
    force_per_ctrl : float
        Generalised force on the slider per unit ``ctrl`` (gear × gain) [N].
    gear : float
        The actuator's gear.
    ctrlrange : tuple of float or None
        ``(lo, hi)`` if the control is limited.
    forcerange : tuple of float or None
        ``(lo, hi)`` if the actuator force is limited [N].
    u_max : float or None
        Largest force magnitude available in both directions [N].
    gravity : float
        ``|model.opt.gravity|`` [m/s²].
    slider_damping, hinge_damping : float
        Joint damping [N s/m], [N m s/rad]; reported only.
    slider_armature, hinge_armature : float
        Joint armature, included in ``params.M`` and ``params.J``.
    slider_range : tuple of float or None
        Slider limits [m] if limited; reported only.
    timestep : float
        ``model.opt.timestep`` [s].
    mass_matrix_rel_err : float
        Largest relative difference between ``mj_fullM`` and eq. 1's mass
        matrix over ``CHECK_ANGLES``.
    """

    params: CartPoleParams
    slider: str
    hinge: str
    actuator: str
    slider_qpos: int
    hinge_qpos: int
    slider_dof: int
    hinge_dof: int
    actuator_id: int
    cart_mass: float
    pole_mass: float
    com_distance: float
    pole_inertia: float
    hinge_sign: int
    upright_qpos: float
    force_per_ctrl: float
    gear: float
    ctrlrange: tuple[float, float] | None
    forcerange: tuple[float, float] | None
    u_max: float | None
    gravity: float
    slider_damping: float
    hinge_damping: float
    slider_armature: float
    hinge_armature: float
    slider_range: tuple[float, float] | None
    timestep: float
    mass_matrix_rel_err: float

    def state(self, qpos: Sequence[float], qvel: Sequence[float]) -> State:
        """``(y, y_dot, theta, theta_dot)`` in nnsmc's convention from MuJoCo's ``qpos``, ``qvel``.

        ``theta = sign · (q - q_upright)`` wrapped to ``[-pi, pi]``.
        """
        s = self.hinge_sign
        theta = math.remainder(s * (float(qpos[self.hinge_qpos]) - self.upright_qpos), 2.0 * math.pi)
        return (float(qpos[self.slider_qpos]), float(qvel[self.slider_dof]), theta, s * float(qvel[self.hinge_dof]))

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (``params`` as :meth:`CartPoleParams.as_dict`)."""
        out = asdict(self)
        out["params"] = self.params.as_dict()
        return out


def object_name(model: mujoco.MjModel, objtype: mujoco.mjtObj, i: int) -> str:
    """The name of object ``i`` of ``objtype`` ("" if it has none)."""
    return mujoco.mj_id2name(model, objtype, i) or ""


def _find_joint(model: mujoco.MjModel, name: str | None, jtype: int, what: str) -> int:
    if name is not None:
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid < 0:
            raise ModelError(f"the model has no joint named {name!r}")
        if model.jnt_type[jid] != jtype:
            raise ModelError(f"joint {name!r} is not a {what} joint")
        return int(jid)
    found = [j for j in range(model.njnt) if model.jnt_type[j] == jtype]
    if len(found) != 1:
        raise ModelError(f"expected exactly one {what} joint, found {len(found)}; name it explicitly")
    return found[0]


def _find_actuator(model: mujoco.MjModel, name: str | None, slider: int) -> int:
    if name is not None:
        aid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
        if aid < 0:
            raise ModelError(f"the model has no actuator named {name!r}")
        candidates = [int(aid)]
    else:
        candidates = [a for a in range(model.nu)
                      if model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT and model.actuator_trnid[a, 0] == slider]
        if len(candidates) != 1:
            raise ModelError(f"expected exactly one actuator on the slider, found {len(candidates)}; name it explicitly")
    aid = candidates[0]
    if model.actuator_trntype[aid] != mujoco.mjtTrn.mjTRN_JOINT or model.actuator_trnid[aid, 0] != slider:
        raise ModelError(f"actuator {object_name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, aid)!r} does not act on the slider")
    is_motor = (model.actuator_dyntype[aid] == mujoco.mjtDyn.mjDYN_NONE
                and model.actuator_gaintype[aid] == mujoco.mjtGain.mjGAIN_FIXED
                and (model.actuator_biastype[aid] == mujoco.mjtBias.mjBIAS_NONE
                     or not np.any(model.actuator_biasprm[aid, :3])))
    if not is_motor:
        raise ModelError("the slider's actuator is not a motor (force = gain · gear · ctrl, no dynamics, no bias)")
    return aid


def _in_subtree(model: mujoco.MjModel, body: int, root: int) -> bool:
    while body > 0:
        if body == root:
            return True
        body = int(model.body_parentid[body])
    return root == 0


def range_of(limited: bool, lohi: np.ndarray) -> tuple[float, float] | None:
    """A joint's or an actuator's ``(low, high)`` range, or None when it is not limited."""
    return (float(lohi[0]), float(lohi[1])) if limited else None


def identify(path: str | Path, slider: str | None = None, hinge: str | None = None,
             actuator: str | None = None) -> Identification:
    """Compile the MJCF file at ``path`` and identify its cart-pendulum parameters.

    Parameters
    ----------
    path : str or Path
        MJCF file (includes are resolved relative to it).
    slider, hinge, actuator : str, optional
        Names of the slide joint, the hinge and the motor; found automatically
        when the model has exactly one of each.

    Returns
    -------
    Identification

    Raises
    ------
    ModelError
        The file cannot be compiled or is not a planar cart-pole.
    """
    return identify_model(compile_file(path), slider, hinge, actuator)


def compile_file(path: str | Path) -> Any:
    """The ``mujoco.MjModel`` of the MJCF file at ``path``, or a one-line :class:`ModelError`
    (the file is missing, or MuJoCo's first line of why it does not compile)."""
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"MJCF file not found: {path}")
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except Exception as exc:  # MuJoCo raises ValueError with a multi-line message
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ModelError(f"cannot compile MJCF {path}: {first}") from None


def identify_model(model: Any, slider: str | None = None, hinge: str | None = None,
                   actuator: str | None = None) -> Identification:
    """Identify the cart-pendulum parameters of a compiled model.

    Parameters
    ----------
    model : mujoco.MjModel or dm_control's wrapped model
        Anything with a ``ptr`` attribute holding an ``MjModel`` is unwrapped.
        The model is not modified; a private ``MjData`` at ``qpos0`` is used.
    slider, hinge, actuator : str, optional
        As for :func:`identify`.

    Returns
    -------
    Identification
    """
    model = getattr(model, "ptr", model)
    if not isinstance(model, mujoco.MjModel):
        raise ModelError(f"expected a mujoco.MjModel, got {type(model).__name__}")
    if model.nv != 2:
        raise ModelError(f"a cart-pole has 2 degrees of freedom (slider and hinge); this model has {model.nv}")
    js = _find_joint(model, slider, mujoco.mjtJoint.mjJNT_SLIDE, "slide")
    jh = _find_joint(model, hinge, mujoco.mjtJoint.mjJNT_HINGE, "hinge")
    act = _find_actuator(model, actuator, js)
    cart_body, pole_body = int(model.jnt_bodyid[js]), int(model.jnt_bodyid[jh])
    if pole_body == cart_body or not _in_subtree(model, pole_body, cart_body):
        raise ModelError("the hinge's body must be a descendant of the slider's body")

    data = mujoco.MjData(model)
    mujoco.mj_resetData(model, data)
    mujoco.mj_forward(model, data)

    # --- geometry of the plane of motion ----------------------------------------
    gvec = np.array(model.opt.gravity, dtype=float)
    g = float(np.linalg.norm(gvec))
    if g == 0.0:
        raise ModelError("gravity is zero: there is no upright to balance")
    up = -gvec / g
    s_ax = np.array(data.xaxis[js], dtype=float)
    a_ax = np.array(data.xaxis[jh], dtype=float)
    s_ax /= np.linalg.norm(s_ax)
    a_ax /= np.linalg.norm(a_ax)
    for label, c in (("slider axis and gravity", s_ax @ up), ("hinge axis and slider axis", a_ax @ s_ax),
                     ("hinge axis and gravity", a_ax @ up)):
        if abs(c) > PLANAR_TOL:
            raise ModelError(f"not a planar cart-pole: the {label} are not perpendicular (cos = {c:.3g})")
    anchor = np.array(data.xanchor[jh], dtype=float)

    # --- masses -----------------------------------------------------------------
    pole_bodies = [b for b in range(model.nbody) if _in_subtree(model, b, pole_body)]
    cart_bodies = [b for b in range(model.nbody) if _in_subtree(model, b, cart_body) and b not in pole_bodies]
    m = float(sum(model.body_mass[b] for b in pole_bodies))
    cart_mass = float(sum(model.body_mass[b] for b in cart_bodies))
    if m <= 0.0 or cart_mass <= 0.0:
        raise ModelError(f"cart mass {cart_mass:g} kg and pole mass {m:g} kg must both be > 0")

    # --- centre of mass, upright reference, sign ---------------------------------
    com = sum(model.body_mass[b] * np.array(data.xipos[b]) for b in pole_bodies) / m
    r0 = com - anchor
    r0p = r0 - (r0 @ a_ax) * a_ax
    l = float(np.linalg.norm(r0p))
    if l < 1e-9:
        raise ModelError("the pole's centre of mass lies on the hinge axis: it has no upright to balance")
    # Angle that rotates r0p onto "up" about the hinge axis (positive qpos = right-handed about the axis).
    phi = math.atan2(float(a_ax @ np.cross(r0p, up)), float(r0p @ up))
    upright = float(model.qpos0[model.jnt_qposadr[jh]]) + phi
    # At upright, d(com)/dq = a × (l up); its slider component gives the sign.
    sign = 1 if float(s_ax @ np.cross(a_ax, up)) > 0 else -1

    # --- inertia about the pole's centre of mass, around the hinge axis -----------
    J = 0.0
    for b in pole_bodies:
        R = np.array(data.ximat[b], dtype=float).reshape(3, 3)
        I_world = R @ np.diag(model.body_inertia[b]) @ R.T
        d = np.array(data.xipos[b]) - com
        d_perp = d - (d @ a_ax) * a_ax
        J += float(a_ax @ I_world @ a_ax) + float(model.body_mass[b]) * float(d_perp @ d_perp)

    ds, dh = int(model.jnt_dofadr[js]), int(model.jnt_dofadr[jh])
    arm_s, arm_h = float(model.dof_armature[ds]), float(model.dof_armature[dh])
    M_eff, J_eff = cart_mass + arm_s, J + arm_h
    L_eq = (J_eff + m * l * l) / (m * l)
    params = CartPoleParams(M=M_eff, m=m, L=L_eq, g=g, J=J_eff, l=l)

    # --- actuator -------------------------------------------------------------------
    gear = float(model.actuator_gear[act, 0])
    k = float(model.actuator_gainprm[act, 0]) * gear
    if k == 0.0:
        raise ModelError("the slider's actuator has zero gain")
    ctrlrange = range_of(bool(model.actuator_ctrllimited[act]), model.actuator_ctrlrange[act])
    forcerange = range_of(bool(model.actuator_forcelimited[act]), model.actuator_forcerange[act])
    u_max: float | None = None
    if ctrlrange is not None:
        lo, hi = sorted((ctrlrange[0] * k, ctrlrange[1] * k))
        u_max = min(-lo, hi)
    if forcerange is not None:  # MuJoCo clamps the actuator's force, then applies it times the gear
        f = min(-forcerange[0], forcerange[1]) * abs(gear)
        u_max = f if u_max is None else min(u_max, f)
    if u_max is not None and u_max <= 0.0:
        raise ModelError(f"the actuator cannot push both ways (force limit {u_max:g} N)")

    err = _mass_matrix_error(model, params, int(model.jnt_qposadr[jh]), upright, sign, ds, dh)
    if err > MASS_MATRIX_TOL:
        raise ModelError(f"the identified parameters do not reproduce MuJoCo's mass matrix "
                         f"(relative error {err:.3g} > {MASS_MATRIX_TOL:g})")

    return Identification(
        params=params,
        slider=object_name(model, mujoco.mjtObj.mjOBJ_JOINT, js),
        hinge=object_name(model, mujoco.mjtObj.mjOBJ_JOINT, jh),
        actuator=object_name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, act),
        slider_qpos=int(model.jnt_qposadr[js]), hinge_qpos=int(model.jnt_qposadr[jh]),
        slider_dof=ds, hinge_dof=dh, actuator_id=act,
        cart_mass=cart_mass, pole_mass=m, com_distance=l, pole_inertia=J,
        hinge_sign=sign, upright_qpos=upright,
        force_per_ctrl=k, gear=gear, ctrlrange=ctrlrange, forcerange=forcerange, u_max=u_max,
        gravity=g,
        slider_damping=float(model.dof_damping[ds]), hinge_damping=float(model.dof_damping[dh]),
        slider_armature=arm_s, hinge_armature=arm_h,
        slider_range=range_of(bool(model.jnt_limited[js]), model.jnt_range[js]),
        timestep=float(model.opt.timestep),
        mass_matrix_rel_err=err,
    )


def _mass_matrix_error(model: mujoco.MjModel, p: CartPoleParams, hinge_qadr: int, upright: float, sign: int,
                       ds: int, dh: int) -> float:
    """Largest relative error of eq. 1's mass matrix against ``mj_fullM`` over ``CHECK_ANGLES``."""
    data = mujoco.MjData(model)
    full = np.zeros((model.nv, model.nv))
    worst = 0.0
    for theta in CHECK_ANGLES:
        mujoco.mj_resetData(model, data)
        data.qpos[hinge_qadr] = upright + sign * theta
        mujoco.mj_forward(model, data)
        mujoco.mj_fullM(model, data, full)
        ours = np.array(mass_matrix(p, theta))
        T = np.diag([1.0, float(sign)])
        expected = T @ ours @ T
        got = full[np.ix_([ds, dh], [ds, dh])]
        scale = float(np.max(np.abs(expected)))
        worst = max(worst, float(np.max(np.abs(got - expected))) / scale)
    return worst
