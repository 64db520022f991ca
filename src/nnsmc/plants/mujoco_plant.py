"""The MuJoCo plant: ``models/cartpole.xml`` (or any cart-pole MJCF) stepped by MuJoCo.

The controller reads ``qpos``/``qvel`` and writes ``ctrl``; the scenario's
accelerations enter as generalised forces ``M(q) a`` written by one compiled
passive-force callback at every RK4 stage, at the analytic plant's stage times
(:mod:`nnsmc.plants.mujoco_disturbance`), so that ``qacc`` gains exactly ``a``
as in the analytic model.  The callback reads each data's own parameters, so
any number of perturbed plants (and sweep trials) share it.

Another cart-pole MJCF (``model_file``) is identified
(:mod:`nnsmc.plants.identify`) and stepped as it is, in nnsmc's convention:
``x = (q_s, v_s, sign (q_h - q_up), sign v_h)`` with the slider's and hinge's
qpos/qvel addresses, the hinge sign and the upright offset, and
``ctrl = u / (gear · gain)`` clipped to the ``ctrlrange`` (the steps where the
requested force exceeded the actuator's limit are counted and reported).  The
scenario's accelerations and pushes are mapped back to those dofs with the
same sign.  The run's ``dt`` and integrator replace the file's; ``mass_scale``
multiplies every moving body's mass and inertia and the joints' armature.

Unmodelled dynamics (all off by default; the analytic model has none of them):
``rail_friction`` (``frictionloss`` of the slider, Coulomb friction [N]),
``hinge_damping`` (viscous, [N m s/rad]) and ``end_stops``: two box geoms at
the ends of the rail that touch the cart through explicit contact pairs
(``condim`` 1, frictionless), the only contacts the twin then has.  A plant with
end stops records the number of cart-stop contacts and their summed normal
force after every step (:meth:`MujocoPlant.annotate` adds them to the
trajectory as ``n_contacts`` and ``contact_force``).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

import mujoco
import numpy as np

from .. import systems
from ..model import State
from ..scenarios import Scenario
from ..resources import row_chunks, trajectory_buffer
from .mujoco_disturbance import N_USERDATA, check_model, ensure_installed
from .mujoco_disturbance import userdata as disturbance_userdata
# the model side, re-exported: scripts import these from here
from .mujoco_model import (INTEGRATORS, MODEL_PATH, POINT_INERTIA, STOP_NAMES, build_foreign_model,  # noqa: F401
                           build_model, full_mass_matrix, load_spec, model_path)


class MujocoPlant:
    """The MJCF twin with the true parameters and the scenario's disturbances.

    Parameters
    ----------
    params : CartPoleParams or another system's parameters
        True plant parameters (mass error applied); their system's twin is stepped.
    scenario : Scenario
        Disturbance terms, applied at every RK4 stage by the compiled callback of
        :mod:`nnsmc.plants.mujoco_disturbance` (this data's userdata holds them).
    dt : float
        MuJoCo time step [s].
    yd : float
        Target position, only moves the visual marker.
    path : path, optional
        Another copy of the twin to edit (its bodies and geoms named as in models/cartpole.xml).
    integrator : {"rk4", "euler"}
    model_file : path, optional
        Any cart-pole MJCF, stepped as it is (identified; ``params`` should then be
        its identified parameters times ``mass_scale``, used for the push lever only).
    slider, hinge, actuator : str, optional
        Names in ``model_file``; found automatically when unique.
    mass_scale : float
        Applied to ``model_file`` (the twin takes the scaled ``params`` instead).
    rail_friction, hinge_damping, end_stops : float, optional
        Unmodelled dynamics (module docstring); ``None`` = off / the model's own.
    """

    name = "mujoco"

    def __init__(self, params: Any, scenario: Scenario, dt: float, yd: float = 2.0,
                 path: str | Path | None = None, integrator: str = "rk4", *, model_file: str | Path | None = None,
                 slider: str | None = None, hinge: str | None = None, actuator: str | None = None,
                 mass_scale: float = 1.0, rail_friction: float | None = None, hinge_damping: float | None = None,
                 end_stops: float | None = None, system: str = systems.DEFAULT) -> None:
        self.params = params
        self.scenario = scenario
        self.dt = float(dt)
        unmodelled = dict(rail_friction=rail_friction, hinge_damping=hinge_damping, end_stops=end_stops)
        self.identification = None
        if model_file is not None:
            self.model, self.identification = build_foreign_model(
                model_file, dt, integrator, mass_scale, slider=slider, hinge=hinge, actuator=actuator, system=system,
                **unmodelled)
        else:
            self.model = build_model(params, dt, yd, path, integrator, **unmodelled)
        self.data = mujoco.MjData(self.model)
        self._qpos = self.data.qpos
        self._qvel = self.data.qvel
        self._ctrl = self.data.ctrl
        # Memoryviews of the same MjData buffers (never reallocated) for step()
        # and state(): indexing one costs a third of a numpy scalar access, and
        # these run every step (benchmarks/bench_step.py).
        self._q_mv = memoryview(self._qpos)
        self._v_mv = memoryview(self._qvel)
        self._u_mv = memoryview(self._ctrl)
        self._warning_installed = False
        self._previous_warning = None
        self._warning_log: list[str] = []
        self._last_time = 0.0
        self._k = 0
        self._fault: str | None = None
        self._setup_mapping()
        # the scenario's parameters for the disturbance callback, written to userdata at every reset
        self._disturbed = scenario.active
        if self._disturbed:
            check_model(self.model, "the MuJoCo plant")
        system = systems.of(params)
        lever = system.push_constants(params)[1] if system.pushes else 0.0
        self._userdata = disturbance_userdata(
            scenario, lever, (self._sign, self._up, self._sq, self._hq, self._sd, self._hd), (self._sa, self._ua))
        self._stops = frozenset(i for i in (mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, n) for n in STOP_NAMES)
                                if i >= 0)
        # the end-stop contacts per row (n, force), rows 0 .. _logged - 1; reserve() sizes it for a run
        self._contact_log = np.empty((1024 if self._stops else 0, 2))
        self._logged = 0
        self._spool: str | None = None
        self._wrench = np.zeros(6)

    @classmethod
    def from_config(cls, cfg: Any, integrator: str = "rk4") -> "MujocoPlant":
        """The MuJoCo plant of a resolved :class:`nnsmc.config.RunConfig` (twin or ``model``)."""
        mj = cfg.mujoco_values() if hasattr(cfg, "mujoco_values") else {}
        kw: dict[str, Any] = {k: mj.get(k) for k in ("rail_friction", "hinge_damping", "end_stops")}
        if mj.get("model") is not None:
            kw.update(model_file=mj["model"], slider=mj.get("slider"), hinge=mj.get("hinge"),
                      actuator=mj.get("actuator"), mass_scale=cfg.run["mass_scale"].value,
                      system=getattr(cfg, "system", systems.DEFAULT))
        return cls(cfg.true_params(), cfg.scenario_obj(), cfg.run["dt"].value, yd=cfg.run["yd"].value,
                   integrator=integrator, **kw)

    # --- qpos/qvel <-> x, force -> ctrl -----------------------------------------------
    def _setup_mapping(self) -> None:
        ident = self.identification
        self._sa, self._ua = 1.0, 0.0  # x1 = sa (q_a - ua): a foreign model's actuated joint may be reversed
        if ident is None:  # the twin: qpos = (x1, x3) in the system's order (QPOS), ctrl = u
            a, b = systems.of(self.params).qpos
            self._sq, self._hq, self._sd, self._hd, self._act = a, b, a, b, 0
            self._sign, self._up, self._gain = 1.0, 0.0, 1.0
            self._ctrl_lo, self._ctrl_hi, self.u_limit = -math.inf, math.inf, None
        elif hasattr(ident, "actuated_qpos"):  # a family system's MJCF (nnsmc.plants.identify_family)
            self._sq, self._hq = ident.actuated_qpos, ident.passive_qpos
            self._sd, self._hd, self._act = ident.actuated_dof, ident.passive_dof, ident.actuator_id
            self._sa, self._ua = float(ident.actuated_sign), float(ident.actuated_offset)
            self._sign, self._up, self._gain = float(ident.passive_sign), float(ident.passive_offset), ident.force_per_ctrl
            lo, hi = ident.ctrlrange if ident.ctrlrange is not None else (-math.inf, math.inf)
            self._ctrl_lo, self._ctrl_hi, self.u_limit = lo, hi, ident.u_max
        else:
            self._sq, self._hq = ident.slider_qpos, ident.hinge_qpos
            self._sd, self._hd, self._act = ident.slider_dof, ident.hinge_dof, ident.actuator_id
            self._sign, self._up, self._gain = float(ident.hinge_sign), ident.upright_qpos, ident.force_per_ctrl
            lo, hi = ident.ctrlrange if ident.ctrlrange is not None else (-math.inf, math.inf)
            self._ctrl_lo, self._ctrl_hi, self.u_limit = lo, hi, ident.u_max
        self._saturated = 0
        self._steps = 0
        # a twin's mapping (its joints in either order, ctrl = u) keeps the per-step path short
        # (benchmarks/bench_step.py) and can run compiled
        plain = ((self._sq, self._hq) in ((0, 1), (1, 0)) and (self._sd, self._hd) == (self._sq, self._hq)
                 and (self._act, self._sign, self._up, self._gain, self._sa, self._ua) == (0, 1.0, 0.0, 1.0, 1.0, 0.0))
        self._mapped = not plain or self.u_limit is not None
        self._swapped = self._sq == 1
        # run_one's columns of y, theta, y_dot, theta_dot in the state row (time, qpos[2], qvel[2])
        self._qm = np.array([1 + self._sq, 1 + self._hq, 3 + self._sd, 3 + self._hd], dtype=np.int64)

    def to_mujoco(self, x: Sequence[float]) -> tuple[float, float, float, float]:
        """``(q_slider, q_hinge, v_slider, v_hinge)`` (actuated and passive joint) for the state ``x`` in
        nnsmc's convention."""
        s, sa = self._sign, self._sa
        return (self._ua + sa * float(x[0]), self._up + s * float(x[2]), sa * float(x[1]), s * float(x[3]))

    def _apply_mapped(self, u: float) -> None:
        a = u / self._gain
        lim = self.u_limit
        if lim is not None and abs(u) > lim:
            self._saturated += 1
        a = self._ctrl_hi if a > self._ctrl_hi else self._ctrl_lo if a < self._ctrl_lo else a
        self._u_mv[self._act] = a

    def _on_warning(self, message: str) -> None:
        # MuJoCo calls this instead of printing (and writing MUJOCO_LOG.TXT); a
        # warning means it zeroed a bad ctrl or reset a bad state: the step is void.
        self._warning_log.append(message.strip())

    def _install(self) -> None:
        if not self._warning_installed:
            self._previous_warning = mujoco.get_mju_user_warning()
            mujoco.set_mju_user_warning(self._on_warning)
            self._warning_installed = True
        if self._disturbed:
            ensure_installed()  # one compiled callback for every disturbed data of the process

    def close(self) -> None:
        """Restore the process-wide warning handler.  Safe to call twice.

        The disturbance callback stays installed: it reads each data's own userdata and
        leaves every other data alone (:mod:`nnsmc.plants.mujoco_disturbance`).
        """
        if self._warning_installed:
            mujoco.set_mju_user_warning(self._previous_warning)
            self._warning_installed = False
            self._previous_warning = None

    def __enter__(self) -> "MujocoPlant":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:  # last resort; the runner closes explicitly
        try:
            self.close()
        except Exception:
            pass

    # --- Plant protocol --------------------------------------------------------
    def reset(self, x0: State) -> None:
        mujoco.mj_resetData(self.model, self.data)
        qs, qh, vs, vh = self.to_mujoco(x0)
        self._qpos[self._sq], self._qpos[self._hq] = qs, qh
        self._qvel[self._sd], self._qvel[self._hd] = vs, vh
        self._warning_log.clear()
        self._install()
        self.data.userdata[:N_USERDATA] = self._userdata  # mj_resetData zeroed it
        mujoco.mj_forward(self.model, self.data)
        self._last_time = self.data.time
        self._k = 0
        self._saturated = 0
        self._steps = 0
        self._logged = 0
        if self._stops:
            self._record_contacts()
        self._fault = self._warning_text() if self._warning_log else None

    def step(self, u: float) -> None:
        if self._mapped:
            self._apply_mapped(u)
            self._steps += 1
        else:
            self._u_mv[0] = u
        data = self.data
        if self._disturbed:  # the RK4 stages at k dt + (0, dt/2, dt/2, dt): the analytic plant's times
            data.time = self._k * self.dt
        mujoco.mj_step(self.model, data)
        # MuJoCo resets a bad state (time back to 0) or zeroes a bad ctrl and only
        # warns: the warning handler's log and time not advancing are the tells.
        t = data.time
        if self._warning_log or not t > self._last_time:
            self._fault = self._warning_text()
        self._last_time = t
        self._k += 1
        if self._stops:
            self._record_contacts()

    @property
    def compiles(self) -> bool:
        """Whether :meth:`run_compiled` can step this plant: the twin's layout, unmapped, no end stops."""
        full = mujoco.mjtState.mjSTATE_FULLPHYSICS
        return not (self._mapped or self._stops or self.model.nu != 1 or mujoco.mj_stateSize(self.model, full) != 5)

    def run_compiled(self, k0: int, k_last: int, law: tuple, u: np.ndarray, sig: np.ndarray, rec: np.ndarray, *,
                     th_lim: float, rail: float, control_every: int) -> tuple[int, int] | None:
        """Steps ``k0 .. k_last`` of :func:`nnsmc.runner.simulate` in compiled code
        (:func:`nnsmc.kernels.run_one`: ``mj_step`` from numba), or ``None`` when this plant's
        step needs Python: a mapped model or actuator limit, end stops (contacts are recorded
        per step), or a state other than the twin's ``(time, qpos[2], qvel[2])``."""
        if not self.compiles:
            return None
        full = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)
        from .. import kernels
        from .analytic import NO_ANALYTIC
        from .mujoco_native import mujoco_functions

        bits = mujoco.mjtState
        spec_in = int(bits.mjSTATE_TIME | bits.mjSTATE_CTRL) if self._disturbed else int(bits.mjSTATE_CTRL)
        st = np.zeros((1, 5))
        cq = np.zeros((1, 2 if self._disturbed else 1))
        mujoco.mj_getState(self.model, self.data, st[0], full)
        mp = np.array([self.model._address], dtype=np.int64)
        dp = np.array([self.data._address], dtype=np.int64)
        k, how = kernels.run_one(True, mujoco_functions(), mp, dp, st, cq, spec_in, full, self._disturbed,
                                 self.data.warning.number, self._qm, *NO_ANALYTIC, k0, k_last, control_every, self.dt,
                                 th_lim, rail, u, sig, *law, rec)
        self._k = min(k, k_last)  # the steps taken
        self._last_time = self.data.time
        if how in (kernels.TIME_STUCK, kernels.WARNED):
            self._fault = self._warning_text()
        return k, how

    def _record_contacts(self) -> None:
        """Cart-stop contacts MuJoCo holds after the last step (its last RK4 stage) or ``mj_forward``."""
        data, n, force = self.data, 0, 0.0
        for i in range(data.ncon):
            c = data.contact[i]
            if c.geom1 in self._stops or c.geom2 in self._stops:
                n += 1
                mujoco.mj_contactForce(self.model, data, i, self._wrench)
                force += float(self._wrench[0])
        log, k = self._contact_log, self._logged
        if k == len(log):  # not reserved for this many rows (a plant stepped by hand): grow
            log = self._contact_log = np.concatenate([log, np.empty((max(len(log), 1024), 2))])
        log[k] = n, force
        self._logged = k + 1

    def reserve(self, n_rows: int, spool_dir: str | None = None) -> None:
        """Room for ``n_rows`` rows of the end-stop contact log, kept as the run's trajectory is
        (:func:`nnsmc.resources.trajectory_buffer`: in memory, or spooled to ``spool_dir``)."""
        self._spool = spool_dir
        if self._stops:
            self._contact_log = trajectory_buffer(n_rows, 2, spool_dir, "the end-stop contact log")

    def state(self) -> State:
        q, v = self._q_mv, self._v_mv
        if self._mapped:
            s = self._sign
            sa = self._sa
            return (sa * (q[self._sq] - self._ua), sa * v[self._sd], s * (q[self._hq] - self._up), s * v[self._hd])
        if self._swapped:
            return (q[1], v[1], q[0], v[0])
        return (q[0], v[0], q[1], v[1])

    def annotate(self, result: Any) -> None:
        """Add what only this plant knows to a finished run (called by :func:`nnsmc.runner.run`).

        * end stops: columns ``n_contacts`` and ``contact_force`` [N] (row k: the
          contacts after the step that ended at t_k, row 0: at the initial state;
          NaN where the run recorded no state), and the metrics
          ``end_stop_contact_time`` (first row with a contact, or None) and
          ``contact_force_max``;
        * an actuator with a force limit: ``actuator_saturated_steps`` and
          ``actuator_saturated_fraction`` (steps whose requested force exceeded the
          limit and was clipped) and ``actuator_u_max``.
        """
        if self._stops:
            data = result.data
            rows, width = data.shape
            out = trajectory_buffer(rows, width + 2, self._spool)
            first_hit, f_max = None, -math.inf
            for first, end in row_chunks(rows):  # a long (spooled) run a chunk at a time
                log = np.full((end - first, 2), np.nan)
                got = self._contact_log[first:min(end, self._logged)]
                log[:len(got)] = got
                log[~np.isfinite(data[first:end, 1]), :] = np.nan
                out[first:end, :width] = data[first:end]
                out[first:end, width:] = log
                hit = np.nonzero(np.nan_to_num(log[:, 0]) > 0)[0]
                if first_hit is None and hit.size:
                    first_hit = float(data[first + hit[0], 0])
                if np.isfinite(log[:, 1]).any():
                    f_max = max(f_max, float(np.nanmax(log[:, 1])))
            result.columns = tuple(result.columns) + ("n_contacts", "contact_force")
            result.data = out
            result.metrics["end_stop_contact_time"] = first_hit
            result.metrics["contact_force_max"] = f_max if math.isfinite(f_max) else None
        if self.u_limit is not None:
            result.metrics["actuator_u_max"] = self.u_limit
            result.metrics["actuator_saturated_steps"] = self._saturated
            result.metrics["actuator_saturated_fraction"] = self._saturated / self._steps if self._steps else 0.0

    def fault(self) -> str | None:
        return self._fault

    def _warning_text(self) -> str:
        counters = self.warnings()
        text = "; ".join(dict.fromkeys(self._warning_log))  # unique, in order
        if counters and text:
            return f"{counters} ({text})"
        return counters or (f"MuJoCo warning: {text}" if text else "MuJoCo reset the simulation")

    def warnings(self) -> str | None:
        """MuJoCo's warning counters as one line, or ``None`` if there are none."""
        found = []
        for i in range(int(mujoco.mjtWarning.mjNWARNING)):
            n = self.data.warning[i].number
            if n:
                found.append(f"{mujoco.mjtWarning(i).name} x{n}")
        return ("MuJoCo warning: " + ", ".join(found)) if found else None
