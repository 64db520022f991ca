"""Identify the parameters of any MJCF model of a family system (docs/systems/identification.md).

:func:`identify_system` (from a compiled :class:`mujoco.MjModel`) and
:func:`identify_system_file` (from a path) read a model of the crane, the Furuta pendulum, the
pendubot or the acrobot written in any way (other names, reversed joint axes, links drawn in
any direction, mass from geoms, gear and gain) and return a :class:`FamilyIdentification`:

* ``params``: the system's ``Params`` (:attr:`nnsmc.systems.System.params_class`) whose
  dynamics equal the model's.  Only the five ``constants()`` enter a system's dynamics; they
  are read from the compiled bodies (masses, centres of mass, inertias about the hinge axes,
  the joints' anchors) as :mod:`nnsmc.plants.identify` does for the cart-pole, and physical
  parameters that reproduce them exactly are chosen (the choices where they are not unique
  are in the docstrings of ``_crane``, ``_furuta``, ``_twolink``);
* for each joint its name, qpos and dof addresses, a sign and an offset such that
  ``x = sign (q - offset)`` follows the system's convention (module docstrings of
  :mod:`nnsmc.systems`), and the actuator's force per unit ``ctrl`` in ``x``'s direction
  (``sign x gear x gain``), its ranges and ``u_max``;
* ``mass_matrix_rel_err`` and ``bias_rel_err``: MuJoCo's ``mj_fullM`` and ``qfrc_bias`` at
  :data:`N_CHECK` random states against the identified model (the mass matrix of the system's
  module and ``h = -M [f1, f2]`` of the compiled terms :func:`nnsmc.kernels.system_terms`),
  both mapped with the signs and offsets.  Either above :data:`REL_TOL` is a
  :class:`~nnsmc.errors.ModelError`: the model has something the system's closed form cannot
  represent (a thick Furuta pendulum, a centre of mass off a two-link's line, an armature on a
  joint whose inertia appears elsewhere in ``M``).

``"cartpole"`` is accepted too: :func:`nnsmc.plants.identify.identify_model` identifies it and
the result is restated in this record (the slider's sign ``+1``, offset ``0``), with the same
two checks.  Joint armature is included where it adds to one constant only (the slider's and
the crane hinge's, the Furuta arm's, the two-link shoulder's) and refused elsewhere; joint
damping is reported only (the analytic models have none).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Sequence

import mujoco
import numpy as np

from .. import systems
from ..errors import ModelError
from .identify import ControlMap, compile_file, identify_model, object_name, range_of

FAMILY = ("cartpole", "crane", "furuta", "pendubot", "acrobot")
# Chosen: axes must be parallel or perpendicular to this tolerance (cosines, or sines, of angles).
AXIS_TOL = 1e-6
# Chosen: the identified model must reproduce mj_fullM and qfrc_bias to this relative error
# (the brief's bound; the packaged twins reach 1e-12 or better, docs/systems/identification.md).
REL_TOL = 1e-8
# Chosen: number of random states of the check, and its seed (so that the check is repeatable).
N_CHECK = 24
CHECK_SEED = 20261218
# A length below this fraction of the model's size counts as zero (a centre of mass on an axis).
_LEN_TOL = 1e-9

_J = mujoco.mjtObj.mjOBJ_JOINT
_A = mujoco.mjtObj.mjOBJ_ACTUATOR
_HINGE, _SLIDE = int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)


@dataclass(frozen=True)
class FamilyIdentification(ControlMap):
    """What :func:`identify_system` found.

    Attributes
    ----------
    system : str
        The system's name (:data:`nnsmc.systems.SYSTEMS`).
    params : object
        The system's ``Params`` reproducing the model's dynamics (armatures included).
    constants : tuple of float
        The five constants read from the bodies (``params`` reproduces them to rounding).
    actuated, passive, actuator : str
        Names of the actuated joint, the passive joint and the motor (``""`` if unnamed).
    actuated_qpos, passive_qpos, actuated_dof, passive_dof : int
        Addresses in ``qpos`` and ``qvel``.
    actuated_sign, passive_sign : int
        ``+1`` or ``-1``: ``x1 = actuated_sign (q_a - actuated_offset)``, ``x2 = actuated_sign q_a'``,
        and the same for ``x3``, ``x4`` with the passive joint.
    actuated_offset, passive_offset : float
        The joints' qpos at the system's equilibrium [rad or m]: upright links, the crane's
        hanging load, the Furuta arm along the world's x, the slider at its drawn position.
    actuated_wraps, passive_wraps : bool
        Whether :meth:`state` wraps the coordinate to ``[-pi, pi]`` (hinges whose angle enters
        the dynamics; not a slider, not the Furuta arm, whose angle is a position to track).
    actuator_id : int
        Index of the motor in ``ctrl``.
    gear, gain : float
        The actuator's gear and gain (``gainprm[0]``).
    force_per_ctrl : float
        Generalised force along ``x1`` per unit ``ctrl``, ``actuated_sign x gear x gain``
        [N or N m]: write ``ctrl = u / force_per_ctrl``.
    ctrlrange, forcerange : tuple of float or None
        ``(lo, hi)`` if limited (``forcerange`` in the actuator's own units, before the gear).
    u_max : float or None
        Largest ``|u|`` available in both directions [N or N m], ``None`` if unlimited.
    actuated_damping, passive_damping : float
        Joint damping; reported only (the analytic models have none).
    actuated_armature, passive_armature : float
        Joint armature; included in ``params`` (a nonzero one that cannot be is refused).
    actuated_range, passive_range : tuple of float or None
        Joint limits in qpos units if limited; reported only.
    gravity : float
        ``|model.opt.gravity|`` [m/s²].
    timestep : float
        ``model.opt.timestep`` [s].
    mass_matrix_rel_err, bias_rel_err : float
        Largest relative error of the identified ``M`` and ``h`` against ``mj_fullM`` and
        ``qfrc_bias`` over :data:`N_CHECK` random states (``M`` per state; ``h`` against the
        largest ``|h|`` of all states, as ``h`` vanishes at rest upright).
    notes : tuple of str
        The choices made where the parameters are not unique.
    """

    system: str
    params: Any
    constants: tuple[float, float, float, float, float]
    actuated: str
    passive: str
    actuator: str
    actuated_qpos: int
    passive_qpos: int
    actuated_dof: int
    passive_dof: int
    actuated_sign: int
    passive_sign: int
    actuated_offset: float
    passive_offset: float
    actuated_wraps: bool
    passive_wraps: bool
    actuator_id: int
    gear: float
    gain: float
    force_per_ctrl: float
    ctrlrange: tuple[float, float] | None
    forcerange: tuple[float, float] | None
    u_max: float | None
    actuated_damping: float
    passive_damping: float
    actuated_armature: float
    passive_armature: float
    actuated_range: tuple[float, float] | None
    passive_range: tuple[float, float] | None
    gravity: float
    timestep: float
    mass_matrix_rel_err: float
    bias_rel_err: float
    notes: tuple[str, ...] = ()

    def state(self, qpos: Sequence[float], qvel: Sequence[float]) -> tuple[float, float, float, float]:
        """``x = (x1, x2, x3, x4)`` in the system's convention from MuJoCo's ``qpos``, ``qvel``."""
        x1 = self.actuated_sign * (float(qpos[self.actuated_qpos]) - self.actuated_offset)
        x3 = self.passive_sign * (float(qpos[self.passive_qpos]) - self.passive_offset)
        if self.actuated_wraps:
            x1 = math.remainder(x1, 2.0 * math.pi)
        if self.passive_wraps:
            x3 = math.remainder(x3, 2.0 * math.pi)
        return (x1, self.actuated_sign * float(qvel[self.actuated_dof]),
                x3, self.passive_sign * float(qvel[self.passive_dof]))

    def to_mujoco(self, x: Sequence[float]) -> tuple[float, float, float, float]:
        """``(qpos_a, qpos_p, qvel_a, qvel_p)`` for the state ``x`` (write them at the addresses)."""
        sa, sp = self.actuated_sign, self.passive_sign
        return (self.actuated_offset + sa * float(x[0]), self.passive_offset + sp * float(x[2]),
                sa * float(x[1]), sp * float(x[3]))

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (``params`` as its ``as_dict()``)."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out["params"] = self.params.as_dict()
        out["constants"] = list(self.constants)
        out["notes"] = list(self.notes)
        return out


# --- reading the model ----------------------------------------------------------------------
def _unit(v: np.ndarray) -> np.ndarray:
    return np.asarray(v, dtype=float) / float(np.linalg.norm(v))


def _perp(v: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """``v`` without its component along the unit vector ``axis``."""
    return v - float(v @ axis) * axis


def _angle(frm: np.ndarray, to: np.ndarray, axis: np.ndarray) -> float:
    """Angle that turns ``frm`` onto ``to`` about ``axis`` (right-handed), both perpendicular to it."""
    return math.atan2(float(axis @ np.cross(frm, to)), float(frm @ to))


def _subtree(model: mujoco.MjModel, root: int) -> list[int]:
    out = []
    for b in range(model.nbody):
        c = b
        while c > 0 and c != root:
            c = int(model.body_parentid[c])
        if c == root and (root > 0 or b == 0):
            out.append(b)
    return out


def _descends(model: mujoco.MjModel, body: int, ancestor: int) -> bool:
    while body > 0:
        body = int(model.body_parentid[body])
        if body == ancestor:
            return True
    return False


class _Bodies:
    """Mass, centre of mass and inertia about an axis of a set of bodies, at ``qpos0``."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, bodies: Sequence[int]) -> None:
        self.model, self.data, self.bodies = model, data, list(bodies)
        self.mass = float(sum(model.body_mass[b] for b in self.bodies))
        self.com = (sum(model.body_mass[b] * np.array(data.xipos[b]) for b in self.bodies) / self.mass
                    if self.mass > 0 else np.zeros(3))

    def inertia(self, axis: np.ndarray, point: np.ndarray) -> float:
        """Moment of inertia about the line through ``point`` along the unit ``axis`` [kg m²]."""
        total = 0.0
        for b in self.bodies:
            R = np.array(self.data.ximat[b], dtype=float).reshape(3, 3)
            I_world = R @ np.diag(self.model.body_inertia[b]) @ R.T
            d = _perp(np.array(self.data.xipos[b]) - point, axis)
            total += float(axis @ I_world @ axis) + float(self.model.body_mass[b]) * float(d @ d)
        return total


@dataclass
class _Found:
    """What a system's reader returns to :func:`identify_system`."""

    params: Any
    constants: tuple[float, float, float, float, float]
    actuated: int
    passive: int
    signs: tuple[int, int]
    offsets: tuple[float, float]
    wraps: tuple[bool, bool]
    notes: tuple[str, ...]


def _a(system: str) -> str:
    """``system`` with its indefinite article ("an acrobot")."""
    return f"an {system}" if system[0] in "aeiou" else f"a {system}"


def _joint_by_name(model: mujoco.MjModel, name: str) -> int:
    jid = mujoco.mj_name2id(model, _J, name)
    if jid < 0:
        raise ModelError(f"the model has no joint named {name!r}")
    return int(jid)


def _jname(model: mujoco.MjModel, j: int) -> str:
    return repr(object_name(model, _J, j) or f"#{j}")


def _check_roles(model: mujoco.MjModel, system: str, actuated: int, passive: int, names: tuple[str | None, str | None],
                 roles: tuple[str, str]) -> None:
    """Refuse joint names that do not match the roles the structure gives."""
    for given, want, role in ((names[0], actuated, roles[0]), (names[1], passive, roles[1])):
        if given is not None and _joint_by_name(model, given) != want:
            raise ModelError(f"joint {given!r} is not the {role} of this {system}: that is {_jname(model, want)}")


def _two_joints(model: mujoco.MjModel, system: str, types: tuple[int, int]) -> tuple[int, int]:
    """The model's two joints ``(j_a, j_b)`` with ``jnt_type == types`` (in that order)."""
    label = {_HINGE: "hinge", _SLIDE: "slide"}
    want = " + ".join(label.get(t, "?") for t in types)
    if model.njnt != 2 or model.nv != 2:
        raise ModelError(f"{_a(system)} has two joints ({want}) and 2 degrees of freedom; this model has "
                         f"{model.njnt} joints and {model.nv} degrees of freedom")
    kinds = [int(model.jnt_type[j]) for j in range(2)]
    if sorted(kinds) != sorted(types):
        have = " + ".join(label.get(k, "ball/free") for k in kinds)
        raise ModelError(f"{_a(system)} has a {want} joint pair; this model has {have}")
    if types[0] == types[1]:
        return 0, 1
    return (0, 1) if kinds[0] == types[0] else (1, 0)


def _serial(model: mujoco.MjModel, j_first: int, j_second: int) -> bool:
    """Whether joint ``j_second``'s body descends from ``j_first``'s (a chain in series)."""
    b1, b2 = int(model.jnt_bodyid[j_first]), int(model.jnt_bodyid[j_second])
    return b1 != b2 and _descends(model, b2, b1)


# --- the systems ----------------------------------------------------------------------------
def _crane(model, data, up, g, names) -> _Found:
    """A trolley on a horizontal slider and a load on a hinge below it.

    The slider's sign is ``+1`` (its axis is the direction of ``y``) and its offset its
    ``qpos0``; the hinge's sign makes a positive ``theta`` swing the load towards ``+y``, its
    offset is the qpos at which the load's centre of mass hangs straight below the pivot.
    A distributed load (first moment ``A = m_load l``, inertia ``I`` about the pivot, hinge
    armature included) has the dynamics of the point load ``m = A²/I`` at ``l = I/A`` with the
    trolley ``M = M_total - m`` (``M_total``: everything on the slider, plus its armature): the
    crane's ``Params`` are that equivalent point-mass crane (unique given ``g``).
    """
    js, jh = _two_joints(model, "crane", (_SLIDE, _HINGE))
    if not _serial(model, js, jh):
        raise ModelError("a crane's hinge must ride on the trolley: the hinge's body must descend from the slider's")
    _check_roles(model, "crane", js, jh, names, ("slider (actuated)", "hinge (passive)"))
    s_ax, h_ax = _unit(data.xaxis[js]), _unit(data.xaxis[jh])
    for label, c in (("slider axis and gravity", s_ax @ up), ("hinge axis and slider axis", h_ax @ s_ax),
                     ("hinge axis and gravity", h_ax @ up)):
        if abs(c) > AXIS_TOL:
            raise ModelError(f"not a planar crane: the {label} are not perpendicular (cos = {c:.3g})")
    cart_root, load_root = int(model.jnt_bodyid[js]), int(model.jnt_bodyid[jh])
    every = _Bodies(model, data, _subtree(model, cart_root))
    load = _Bodies(model, data, _subtree(model, load_root))
    anchor = np.array(data.xanchor[jh], dtype=float)
    r = _perp(load.com - anchor, h_ax)
    l_true = float(np.linalg.norm(r))
    if load.mass <= 0 or l_true <= _LEN_TOL * max(1.0, float(np.linalg.norm(load.com))):
        raise ModelError("the crane's load has no mass or its centre of mass lies on the hinge axis: it does not sway")
    ds, dh = int(model.jnt_dofadr[js]), int(model.jnt_dofadr[jh])
    down = -up
    sign = 1 if float(s_ax @ np.cross(h_ax, down)) > 0 else -1
    hang = float(model.qpos0[model.jnt_qposadr[jh]]) + _angle(r, down, h_ax)
    m_total = every.mass + float(model.dof_armature[ds])
    first = load.mass * l_true
    inertia = load.inertia(h_ax, anchor) + float(model.dof_armature[dh])
    mod = systems.get("crane").mod
    m_eq, l_eq = first * first / inertia, inertia / first
    if not m_total - m_eq > 0:
        raise ModelError(f"the crane's trolley has no mass (everything on the slider: {m_total:g} kg)")
    p = _params(mod, M=m_total - m_eq, m=m_eq, l=l_eq, g=g)
    consts = (first, inertia, m_total * inertia, -first * first * g, -m_total * first * g)
    notes = (f"the load (mass {load.mass:.6g} kg, centre of mass {l_true:.6g} m from the pivot, inertia "
             f"{inertia:.6g} kg m^2 about it) is the equivalent point load m = A^2/I at l = I/A",)
    return _Found(p, consts, js, jh, (1, sign), (float(model.qpos0[model.jnt_qposadr[js]]), hang),
                  (False, True), notes)


def _furuta(model, data, up, g, names) -> _Found:
    """An arm turning about the vertical and a pendulum hinged on the arm's own axis.

    Read from the bodies: ``J_arm`` (everything turning with the arm but not with the pendulum,
    about the arm's axis, plus the arm's armature), the arm's radius ``L_r`` (horizontal distance
    from the arm's axis to the pendulum's pivot), the pendulum's mass ``m``, the distance ``l``
    of its centre of mass from the hinge axis and its inertia ``J2`` about that axis.  Then
    ``J0 = J_arm + m L_r²``, ``K = m L_r l``, ``G = m g l``.  The module's ``Params`` are two
    uniform thin rods: the rod of the same ``m l`` and ``J2`` (mass ``4 (m l)²/(3 J2)``, length
    ``3 J2/(2 m l)``) and the arm rod that makes ``J0`` (unique given ``g``; refused if that arm
    would need a mass <= 0).  The arm's sign is ``+1`` if its axis points up; its offset puts
    ``phi = 0`` with the arm along the world's x (y if gravity is along x).  The pendulum's sign
    is ``+1`` if its axis points outwards along the arm; its offset is the upright.
    """
    ja, jp = _two_joints(model, "furuta", (_HINGE, _HINGE))
    if _serial(model, jp, ja):
        ja, jp = jp, ja
    if not _serial(model, ja, jp):
        raise ModelError("a Furuta pendulum's two hinges must be in series (the pendulum on the arm)")
    _check_roles(model, "furuta", ja, jp, names, ("arm (actuated)", "pendulum (passive)"))
    a_ax, p_ax = _unit(data.xaxis[ja]), _unit(data.xaxis[jp])
    if float(np.linalg.norm(np.cross(a_ax, up))) > AXIS_TOL:
        raise ModelError(f"not a Furuta pendulum: the arm's axis is not vertical (cos to gravity = {a_ax @ up:.6g})")
    anchor_a, anchor_p = np.array(data.xanchor[ja], dtype=float), np.array(data.xanchor[jp], dtype=float)
    radius = _perp(anchor_p - anchor_a, up)
    L_r = float(np.linalg.norm(radius))
    if L_r <= _LEN_TOL * max(1.0, float(np.linalg.norm(anchor_p))):
        raise ModelError("not a Furuta pendulum: the pendulum's hinge lies on the arm's axis")
    e_r = radius / L_r
    if float(np.linalg.norm(np.cross(p_ax, e_r))) > AXIS_TOL:
        raise ModelError(f"not a Furuta pendulum: the pendulum's hinge axis is not along the arm "
                         f"(cos = {p_ax @ e_r:.6g})")
    pend_bodies = _subtree(model, int(model.jnt_bodyid[jp]))
    arm = _Bodies(model, data, [b for b in _subtree(model, int(model.jnt_bodyid[ja])) if b not in pend_bodies])
    pend = _Bodies(model, data, pend_bodies)
    r = _perp(pend.com - anchor_p, e_r)
    l = float(np.linalg.norm(r))  # noqa: E741
    if pend.mass <= 0 or l <= _LEN_TOL * max(1.0, L_r):
        raise ModelError("the Furuta pendulum has no mass or its centre of mass lies on its hinge axis")
    da, dp = int(model.jnt_dofadr[ja]), int(model.jnt_dofadr[jp])
    if model.dof_armature[dp] != 0:
        raise ModelError(f"the pendulum's hinge {_jname(model, jp)} has armature {model.dof_armature[dp]:g}: it would "
                         f"add to M22 only, which the Furuta model cannot represent (J2 is also in M11 and h)")
    j_arm = arm.inertia(up, anchor_a) + float(model.dof_armature[da])
    j2 = pend.inertia(p_ax, anchor_p)
    first = pend.mass * l
    consts = (j_arm + pend.mass * L_r * L_r, j2, first * L_r, first * g, 0.0)
    # the thin rods of the same constants: m_p l_p = m l, m_p L_p² / 3 = J2, m_p L_r l_p = K
    l_p = 0.75 * j2 / first
    m_p = first / l_p
    m_r = 3.0 * (consts[0] - m_p * L_r * L_r) / (L_r * L_r)
    if not m_r > 0:
        raise ModelError(f"the Furuta arm is too light for the thin-rod model: the equivalent rod pendulum "
                         f"({m_p:.4g} kg) needs an arm inertia above {(m_p - pend.mass) * L_r * L_r:.4g} kg m^2, "
                         f"the arm has {j_arm:.4g}")
    mod = systems.get("furuta").mod
    p = _params(mod, m_r=m_r, L_r=L_r, m_p=m_p, L_p=2.0 * l_p, g=g)
    sign_a = 1 if float(a_ax @ up) > 0 else -1
    ref = _perp(np.array([1.0, 0.0, 0.0]), up)
    if float(np.linalg.norm(ref)) < 1e-6:
        ref = _perp(np.array([0.0, 1.0, 0.0]), up)
    phi0 = _angle(_unit(ref), e_r, up)
    off_a = float(model.qpos0[model.jnt_qposadr[ja]]) - sign_a * phi0
    sign_p = 1 if float(p_ax @ e_r) > 0 else -1
    off_p = float(model.qpos0[model.jnt_qposadr[jp]]) + _angle(r, up, p_ax)
    notes = (f"the pendulum (mass {pend.mass:.6g} kg, centre of mass {l:.6g} m from the hinge, J2 = {j2:.6g} kg m^2) "
             f"and the arm (J_arm = {j_arm:.6g} kg m^2) are the thin rods of the same constants",)
    return _Found(p, consts, ja, jp, (sign_a, sign_p), (off_a, off_p), (False, True), notes)


def _twolink(model, data, up, g, names, system) -> _Found:
    """Two parallel horizontal hinges in series: shoulder (on the base) and elbow.

    Read from the bodies: ``L1`` (distance between the hinge axes), link 1's mass ``m1``
    (everything turning with the shoulder but not the elbow), centre of mass ``l1`` along the
    shoulder-to-elbow line and inertia ``J1`` about it (plus the shoulder's armature), link 2's
    ``m2``, ``l2``, ``J2``, and ``L2``, which is drawn only: the farthest reach of link 2's
    geoms from the elbow axis (:func:`_reach`; ``2 l2``, or ``L1``, if it has none).  These are the module's
    parameters as they are (``g`` from the gravity).  Signs: the shoulder's is ``+1`` if its axis
    points along the world's +y (+x, +z if it has no y component), the elbow's is the same if
    the two axes point the same way.  Offsets: the shoulder's puts the elbow straight above it,
    the elbow's puts link 2's centre of mass in line with link 1.
    """
    j1, j2 = _two_joints(model, system, (_HINGE, _HINGE))
    if _serial(model, j2, j1):
        j1, j2 = j2, j1
    if not _serial(model, j1, j2):
        raise ModelError(f"{_a(system)}'s two hinges must be in series (link 2 on link 1)")
    shoulder_driven = systems.get(system).mod.DRIVE.order == (0, 1)  # the pendubot's; else the elbow (acrobot)
    roles = ("shoulder (actuated)", "elbow (passive)") if shoulder_driven else ("elbow (actuated)",
                                                                                "shoulder (passive)")
    act, pas = (j1, j2) if shoulder_driven else (j2, j1)
    _check_roles(model, system, act, pas, names, roles)
    a1, a2 = _unit(data.xaxis[j1]), _unit(data.xaxis[j2])
    if float(np.linalg.norm(np.cross(a1, a2))) > AXIS_TOL:
        raise ModelError(f"not a planar {system}: the shoulder and elbow axes are not parallel (cos = {a1 @ a2:.6g})")
    if abs(float(a1 @ up)) > AXIS_TOL:
        raise ModelError(f"not {_a(system)}: the hinge axes are not horizontal (cos to gravity = {a1 @ up:.3g})")
    anchor1, anchor2 = np.array(data.xanchor[j1], dtype=float), np.array(data.xanchor[j2], dtype=float)
    d = _perp(anchor2 - anchor1, a1)
    L1 = float(np.linalg.norm(d))
    scale = max(1.0, float(np.linalg.norm(anchor2)))
    if L1 <= _LEN_TOL * scale:
        raise ModelError(f"not {_a(system)}: the elbow's axis coincides with the shoulder's")
    e1 = d / L1
    link2_bodies = _subtree(model, int(model.jnt_bodyid[j2]))
    link1 = _Bodies(model, data, [b for b in _subtree(model, int(model.jnt_bodyid[j1])) if b not in link2_bodies])
    link2 = _Bodies(model, data, link2_bodies)
    if link1.mass <= 0 or link2.mass <= 0:
        raise ModelError(f"{_a(system)}'s links must both have mass (link 1: {link1.mass:g} kg, "
                         f"link 2: {link2.mass:g} kg)")
    r1 = _perp(link1.com - anchor1, a1)
    l1, off_line = float(r1 @ e1), float(np.linalg.norm(_perp(r1, e1)))
    if off_line > 1e-9 * L1 or l1 < -1e-12 * L1:
        raise ModelError(f"not the two-link model: link 1's centre of mass is not on the line from the shoulder to the "
                         f"elbow (along it {l1:.6g} m, off it {off_line:.3g} m)")
    l1 = max(l1, 0.0)
    r2 = _perp(link2.com - anchor2, a1)
    l2 = float(np.linalg.norm(r2))
    if l2 <= _LEN_TOL * scale:
        r2, l2 = e1.copy(), 0.0  # link 2 balanced on the elbow: no angle to align, q2 = 0 as drawn
    d1, d2 = int(model.jnt_dofadr[j1]), int(model.jnt_dofadr[j2])
    if model.dof_armature[d2] != 0:
        raise ModelError(f"the elbow {_jname(model, j2)} has armature {model.dof_armature[d2]:g}: it would add to M22 "
                         f"only, which the two-link model cannot represent (theta2 is also in M11 and M12)")
    J1 = link1.inertia(a1, link1.com) + float(model.dof_armature[d1])
    J2 = link2.inertia(a1, link2.com)
    L2 = _reach(model, data, link2_bodies, anchor2, a1) or (2.0 * l2 if l2 > 0 else L1)
    mod = systems.get(system).mod
    p = _params(mod, m1=link1.mass, m2=link2.mass, L1=L1, L2=L2, l1=l1, l2=l2, J1=J1, J2=J2, g=g)
    consts = tuple(float(c) for c in mod.constants(p))
    for world in (np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])):
        c = float(a1 @ world)
        if abs(c) > AXIS_TOL:
            sign1 = 1 if c > 0 else -1
            break
    sign2 = sign1 if float(a1 @ a2) > 0 else -sign1
    off1 = float(model.qpos0[model.jnt_qposadr[j1]]) + _angle(e1, up, a1)
    off2 = float(model.qpos0[model.jnt_qposadr[j2]]) + _angle(r2, e1, a2)
    notes = (f"L2 = {L2:.6g} m is drawn only (the farthest reach of link 2's geoms from the elbow axis)",)
    signs, offs = ((sign1, sign2), (off1, off2)) if shoulder_driven else ((sign2, sign1), (off2, off1))
    return _Found(p, consts, act, pas, signs, offs, (True, True), notes)  # type: ignore[arg-type]


def _reach(model: mujoco.MjModel, data: mujoco.MjData, bodies: Sequence[int], point: np.ndarray,
           axis: np.ndarray) -> float:
    """Farthest distance from the line (``point``, ``axis``) of the geoms' centres, and of the
    ends of their segments for capsules and cylinders (a link's tip, not its rounded cap)."""
    reach = 0.0
    for k in range(model.ngeom):
        if int(model.geom_bodyid[k]) not in bodies:
            continue
        centre = np.array(data.geom_xpos[k], dtype=float)
        ends = [centre]
        if int(model.geom_type[k]) in (int(mujoco.mjtGeom.mjGEOM_CAPSULE), int(mujoco.mjtGeom.mjGEOM_CYLINDER)):
            half = float(model.geom_size[k, 1]) * np.array(data.geom_xmat[k], dtype=float).reshape(3, 3)[:, 2]
            ends = [centre - half, centre + half]
        reach = max([reach] + [float(np.linalg.norm(_perp(e - point, axis))) for e in ends])
    return reach


def _params(mod: Any, **values: float) -> Any:
    try:
        return mod.Params(**values)
    except ValueError as exc:  # InputError: parameters outside what the closed form steps
        raise ModelError(f"the identified {mod.NAME} parameters are not allowed: {exc}") from None


def _cartpole(model: mujoco.MjModel, names, actuator) -> tuple[_Found, int]:
    """The cart-pole, by :func:`nnsmc.plants.identify.identify_model` (slider sign +1, offset 0)."""
    from .identify import identify_model

    ident = identify_model(model, names[0], names[1], actuator)
    js, jh = ident.slider_qpos, ident.hinge_qpos
    jid = [j for j in range(model.njnt) if int(model.jnt_qposadr[j]) in (js, jh)]
    j_s = next(j for j in jid if int(model.jnt_qposadr[j]) == js)
    j_h = next(j for j in jid if int(model.jnt_qposadr[j]) == jh)
    found = _Found(ident.params, tuple(float(c) for c in systems.get("cartpole").mod.constants(ident.params)),
                   j_s, j_h, (1, ident.hinge_sign), (0.0, ident.upright_qpos), (False, True),
                   ("identified by nnsmc.plants.identify (the cart-pole's own identification)",))
    return found, ident.actuator_id


# --- the actuator ---------------------------------------------------------------------------
def _actuator(model: mujoco.MjModel, system: str, name: str | None, actuated: int, passive: int) -> int:
    def on(a: int) -> int:
        return int(model.actuator_trnid[a, 0]) if model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT else -1

    if name is not None:
        aid = mujoco.mj_name2id(model, _A, name)
        if aid < 0:
            raise ModelError(f"the model has no actuator named {name!r}")
        aid = int(aid)
    else:
        mine = [a for a in range(model.nu) if on(a) == actuated]
        if len(mine) != 1:
            driven = [a for a in range(model.nu) if on(a) == passive]
            if not mine and driven:
                aid = driven[0]  # refused below, with the joint it drives
            else:
                raise ModelError(f"expected exactly one actuator on the {system}'s actuated joint "
                                 f"{_jname(model, actuated)}, found {len(mine)}; name it explicitly")
        else:
            aid = mine[0]
    aname = object_name(model, _A, aid) or f"#{aid}"
    if on(aid) == passive:
        raise ModelError(f"actuator {aname!r} drives {_jname(model, passive)}, the passive joint of this {system}; "
                         f"its motor must drive {_jname(model, actuated)}")
    if on(aid) != actuated:
        raise ModelError(f"actuator {aname!r} does not drive the {system}'s actuated joint {_jname(model, actuated)}")
    for a in range(model.nu):
        if a != aid and (on(a) == passive or not _is_motor(model, a)):
            where = _jname(model, on(a)) if on(a) >= 0 else "no joint"
            raise ModelError(f"{_a(system)} has one input: actuator {object_name(model, _A, a) or a!r} (on {where}) would "
                             f"be a second one that drives the passive joint or pushes at ctrl = 0")
    if not _is_motor(model, aid):
        raise ModelError(f"actuator {aname!r} is not a motor (force = gain x gear x ctrl, no dynamics, no bias)")
    return aid


def _is_motor(model: mujoco.MjModel, a: int) -> bool:
    return bool(model.actuator_dyntype[a] == mujoco.mjtDyn.mjDYN_NONE
                and model.actuator_gaintype[a] == mujoco.mjtGain.mjGAIN_FIXED
                and (model.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_NONE
                     or not np.any(model.actuator_biasprm[a, :3])))


# --- the check ------------------------------------------------------------------------------
def _check(model: mujoco.MjModel, system: str, f: _Found, dofs: tuple[int, int],
           qadr: tuple[int, int]) -> tuple[float, float]:
    """``(mass_matrix_rel_err, bias_rel_err)`` of the identified model at :data:`N_CHECK` random states."""
    s = systems.get(system)
    rng = np.random.default_rng(CHECK_SEED)
    data = mujoco.MjData(model)
    full = np.zeros((2, 2))
    T = np.diag([float(f.signs[0]), float(f.signs[1])])
    idx = list(dofs)
    worst_m, worst_h, h_scale = 0.0, 0.0, 0.0
    for _ in range(N_CHECK):
        x = np.array([rng.uniform(-math.pi, math.pi), rng.uniform(-2.0, 2.0),
                      rng.uniform(-math.pi, math.pi), rng.uniform(-2.0, 2.0)])
        mujoco.mj_resetData(model, data)
        data.qpos[qadr[0]] = f.offsets[0] + f.signs[0] * x[0]
        data.qpos[qadr[1]] = f.offsets[1] + f.signs[1] * x[2]
        data.qvel[dofs[0]], data.qvel[dofs[1]] = f.signs[0] * x[1], f.signs[1] * x[3]
        mujoco.mj_forward(model, data)
        mujoco.mj_fullM(model, data, full)
        got_m = T @ full[np.ix_(idx, idx)] @ T
        got_h = T @ np.array(data.qfrc_bias)[idx]
        ours_m = s.mass_matrix(f.params, x)
        f1, f2, _, _ = s.terms(f.params, x)
        ours_h = -ours_m @ np.array([f1, f2])  # M x'' + h = (u, 0) at u = 0
        worst_m = max(worst_m, float(np.max(np.abs(got_m - ours_m))) / float(np.max(np.abs(ours_m))))
        worst_h = max(worst_h, float(np.max(np.abs(got_h - ours_h))))
        h_scale = max(h_scale, float(np.max(np.abs(ours_h))))
    return worst_m, worst_h / h_scale if h_scale > 0 else worst_h


# --- the entry points -----------------------------------------------------------------------
def identify_system(model: Any, system: str, actuated: str | None = None, passive: str | None = None,
                    actuator: str | None = None) -> FamilyIdentification:
    """Identify the ``system`` parameters of a compiled model and its mapping to ``x``.

    Parameters
    ----------
    model : mujoco.MjModel or dm_control's wrapped model
        Anything with a ``ptr`` attribute holding an ``MjModel`` is unwrapped.  Not modified;
        a private ``MjData`` at ``qpos0`` is used.
    system : {"crane", "furuta", "pendubot", "acrobot", "cartpole"}
        Which member of the family the model is.
    actuated, passive, actuator : str, optional
        Names of the actuated joint, the passive joint and the motor; found from the model's
        structure when omitted (a given name must agree with it).

    Returns
    -------
    FamilyIdentification

    Raises
    ------
    ModelError
        The model is not of that kind (wrong joint types or count, a non-planar geometry, the
        motor on the wrong joint, extra degrees of freedom or actuators), or the identified model
        does not reproduce MuJoCo's mass matrix and bias forces to :data:`REL_TOL`.
    """
    model = getattr(model, "ptr", model)
    if not isinstance(model, mujoco.MjModel):
        raise ModelError(f"expected a mujoco.MjModel, got {type(model).__name__}")
    if system not in FAMILY:
        raise ModelError(f"cannot identify system {system!r}; known: {', '.join(FAMILY)}")
    gvec = np.array(model.opt.gravity, dtype=float)
    g = float(np.linalg.norm(gvec))
    if g == 0.0:
        raise ModelError("gravity is zero: there is no upright (or hanging) equilibrium")
    up = -gvec / g
    if model.neq:
        raise ModelError(f"the model has {model.neq} equality constraints: a {system} has none")
    if np.any(model.body_gravcomp):
        raise ModelError(f"the model compensates gravity on some bodies (gravcomp): a {system} has no such force")
    data = mujoco.MjData(model)
    mujoco.mj_resetData(model, data)
    mujoco.mj_forward(model, data)
    names = (actuated, passive)
    if system == "cartpole":
        found, aid = _cartpole(model, names, actuator)
    else:
        if system == "crane":
            found = _crane(model, data, up, g, names)
        elif system == "furuta":
            found = _furuta(model, data, up, g, names)
        else:
            found = _twolink(model, data, up, g, names, system)
        for j in (found.actuated, found.passive):
            if model.jnt_stiffness[j] != 0:
                raise ModelError(f"joint {_jname(model, j)} has a spring (stiffness {model.jnt_stiffness[j]:g}): "
                                 f"the {system} model has none")
        aid = _actuator(model, system, actuator, found.actuated, found.passive)
    ja, jp = found.actuated, found.passive
    da, dp = int(model.jnt_dofadr[ja]), int(model.jnt_dofadr[jp])
    qa, qp = int(model.jnt_qposadr[ja]), int(model.jnt_qposadr[jp])

    gear = float(model.actuator_gear[aid, 0])
    gain = float(model.actuator_gainprm[aid, 0])
    k = found.signs[0] * gear * gain
    if k == 0.0:
        raise ModelError(f"actuator {object_name(model, _A, aid)!r} has zero gain or gear")
    ctrlrange = range_of(bool(model.actuator_ctrllimited[aid]), model.actuator_ctrlrange[aid])
    forcerange = range_of(bool(model.actuator_forcelimited[aid]), model.actuator_forcerange[aid])
    u_max: float | None = None
    if ctrlrange is not None:
        lo, hi = sorted((ctrlrange[0] * k, ctrlrange[1] * k))
        u_max = min(-lo, hi)
    if forcerange is not None:  # MuJoCo clamps gain x ctrl to forcerange, then multiplies by the gear
        lo, hi = sorted((forcerange[0] * gear * found.signs[0], forcerange[1] * gear * found.signs[0]))
        f_lim = min(-lo, hi)
        u_max = f_lim if u_max is None else min(u_max, f_lim)
    if u_max is not None and u_max <= 0.0:
        raise ModelError(f"the actuator cannot push both ways (limit {u_max:g})")

    err_m, err_h = _check(model, system, found, (da, dp), (qa, qp))
    for label, err in (("mass matrix", err_m), ("bias forces", err_h)):
        if not err <= REL_TOL:
            raise ModelError(f"the identified {system} does not reproduce MuJoCo's {label} (relative error "
                             f"{err:.3g} > {REL_TOL:g}): the model is not of the {system}'s form")
    return FamilyIdentification(
        system=system, params=found.params,
        constants=tuple(float(c) for c in found.constants),  # type: ignore[arg-type]
        actuated=object_name(model, _J, ja), passive=object_name(model, _J, jp), actuator=object_name(model, _A, aid),
        actuated_qpos=qa, passive_qpos=qp, actuated_dof=da, passive_dof=dp,
        actuated_sign=int(found.signs[0]), passive_sign=int(found.signs[1]),
        actuated_offset=float(found.offsets[0]), passive_offset=float(found.offsets[1]),
        actuated_wraps=found.wraps[0], passive_wraps=found.wraps[1],
        actuator_id=aid, gear=gear, gain=gain, force_per_ctrl=k,
        ctrlrange=ctrlrange, forcerange=forcerange, u_max=u_max,
        actuated_damping=float(model.dof_damping[da]), passive_damping=float(model.dof_damping[dp]),
        actuated_armature=float(model.dof_armature[da]), passive_armature=float(model.dof_armature[dp]),
        actuated_range=range_of(bool(model.jnt_limited[ja]), model.jnt_range[ja]),
        passive_range=range_of(bool(model.jnt_limited[jp]), model.jnt_range[jp]),
        gravity=g, timestep=float(model.opt.timestep),
        mass_matrix_rel_err=err_m, bias_rel_err=err_h, notes=found.notes,
    )


def identify_system_file(path: str | Path, system: str, actuated: str | None = None, passive: str | None = None,
                         actuator: str | None = None) -> FamilyIdentification:
    """Compile the MJCF file at ``path`` and :func:`identify_system` it as ``system``.

    Raises
    ------
    ModelError
        The file is missing or does not compile (MuJoCo's first line), or as :func:`identify_system`.
    """
    return identify_system(compile_file(path), system, actuated, passive, actuator)


def identify_for_run(source: Any, system: str, actuated: str | None = None, passive: str | None = None,
                     actuator: str | None = None) -> Any:
    """The identification a run of ``system`` uses for an MJCF file or a compiled model (``source``):
    the cart-pendulum's own :class:`nnsmc.plants.identify.Identification` where the system declares
    it (:attr:`nnsmc.systems.System.own_identification`), else :func:`identify_system` (``_file``)."""
    model = compile_file(source) if isinstance(source, (str, Path)) else source
    if systems.get(system).own_identification:
        return identify_model(model, actuated, passive, actuator)
    return identify_system(model, system, actuated, passive, actuator)
