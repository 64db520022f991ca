"""``render_mode="rgb_array"``: the videos' :class:`~nnsmc.report.video.FrameRenderer` on a one-frame job.

A video's :class:`~nnsmc.report.video.Job` holds the sampled states of a recorded
run; here it holds one frame, which :meth:`EnvRenderer.frame` overwrites with the
environment's current state, force and time before drawing it.  So an environment's
frame is a video's frame: the same twin, camera, force arrow and caption.
"""

from __future__ import annotations

from dataclasses import asdict
from typing import Any

import numpy as np

from ..model import CartPoleParams, State
from ..report import gl
from ..report.video.settings import FPS, Job, Panel, VideoSettings


def prepare_backend() -> None:
    """Choose the headless GL backend (``MUJOCO_GL``) if mujoco is not imported yet (the videos' rules)."""
    if gl.active_backend() is None:
        gl.select_backend(None)


class EnvRenderer:
    """Frames of one environment; the GL context is made at the first frame and freed by :meth:`close`.

    Parameters
    ----------
    params : CartPoleParams
        The true plant (drawn as the videos draw a run).
    yd, dt : float
        Target (the marker) and plant step.
    title : str
        First caption line after the time.
    u_ref : float
        Force of a full-length arrow [N].
    settings : VideoSettings
        Width, height and camera.
    end_stops : float, optional
        The MuJoCo plant's end stops, drawn.
    """

    def __init__(self, params: CartPoleParams, yd: float, dt: float, title: str, u_ref: float,
                 settings: VideoSettings, end_stops: float | None = None) -> None:
        settings.check()
        panel = Panel(params=asdict(params), dt=dt, yd=yd, states=np.zeros((1, 4)), u=np.zeros(1),
                      ended=np.zeros(1, dtype=bool), title=title, t_end=0.0, end_stops=end_stops)
        self.job = Job(panels=[panel], times=np.zeros(1), width=settings.width, height=settings.height,
                       camera=settings.camera, u_ref=u_ref, fps=FPS, samples=settings.samples)
        self._renderer: Any = None

    def frame(self, t: float, x: State, u: float) -> np.ndarray:
        """The image (H, W, 3) uint8 of state ``x`` with force ``u`` at time ``t`` (a new array)."""
        from ..report.video.frames import FrameRenderer  # imports mujoco: only when a frame is drawn

        panel = self.job.panels[0]
        panel.states[0] = x
        panel.u[0] = u
        self.job.times[0] = t
        if self._renderer is None:
            self._renderer = FrameRenderer(self.job)
        return self._renderer.frame(0)

    def close(self) -> None:
        """Free the GL context (under OSMesa an open one prints "Exception ignored" at exit).  Safe twice."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
