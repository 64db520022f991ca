"""What a running sweep shows: a bar on a terminal, one-line updates elsewhere.

The executors tell :class:`SweepProgress` how far each chunk is
(:meth:`SweepProgress.chunk`, fed by :class:`nnsmc.sweep.engine.Ticker` several
times a second) and when it is written (:meth:`SweepProgress.chunk_done`).  On a
terminal that reports its width the display is a ``tqdm`` bar; when the stream is
not a terminal, or the terminal reports no width (0 columns, as some containers
and CI runners do), it prints one line at every :data:`LINE_STEP` of the sweep and
at least every :data:`LINE_EVERY_S` (a log stays short and readable).
"""

from __future__ import annotations

import math
import os
import sys
import threading
import time
from typing import TextIO

# one-line updates (chosen): a line at every 5 % of the sweep, and after 10 s without one
LINE_STEP = 0.05
LINE_EVERY_S = 10.0
COMPILING = "sweep: compiling kernels ... (numba: a few seconds on first use, then loaded from its cache)"


def terminal_width(stream: TextIO) -> int:
    """Columns of the terminal ``stream`` writes to; 0 when it is not a terminal or reports no width."""
    try:
        fd = stream.fileno()
        return os.get_terminal_size(fd).columns if os.isatty(fd) else 0
    except (AttributeError, OSError, ValueError):  # no file descriptor (a StringIO), or not a terminal
        return 0


def _duration(s: float) -> str:
    if not math.isfinite(s):
        return "?"
    s = int(round(s))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60:02d}:{s % 60:02d}"


class SweepProgress:
    """Progress of a sweep of ``total`` trials, ``initial`` of them found finished.

    Parameters
    ----------
    total, initial : int
        Trials of the sweep, and those already done (a resumed sweep).
    steps_per_trial : int
        Steps of one trial (for the trial-steps/s rate).
    stream : file, optional
        Where to write (default ``sys.stderr``).
    bar : bool, optional
        A bar (True) or one-line updates (False); default: a bar when ``stream``
        is a terminal that reports a width (:func:`terminal_width`).
    announce : bool
        First say that the kernels are being compiled (:data:`COMPILING`): the
        first chunk's first step compiles them, or loads them from numba's cache.
    """

    def __init__(self, total: int, initial: int, steps_per_trial: int, stream: TextIO | None = None,
                 bar: bool | None = None, announce: bool = False) -> None:
        self.stream = sys.stderr if stream is None else stream
        self.total, self.initial, self.steps_per_trial = total, initial, steps_per_trial
        self.partial: dict[tuple[str, int], float] = {}  # running chunks: trials done so far
        self.done = 0  # trials of the chunks written in this session
        self.written: set[tuple[str, int]] = set()
        self.t0 = time.monotonic()
        self.lock = threading.Lock()
        self.next_line, self.last_line_t = 1, self.t0  # the next line is due at next_line * LINE_STEP
        if bar is None:
            bar = terminal_width(self.stream) > 0
        self.bar = None
        if announce:
            self._write(COMPILING)
        if bar:
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=initial, unit="trial", desc="sweep", file=self.stream,
                            dynamic_ncols=True, smoothing=0.1, mininterval=0, miniters=0,  # Ticker throttles
                            bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.0f}/{total} "
                                       "[{elapsed}<{remaining}, {rate_fmt}{postfix}]")

    # --- what the executors report -------------------------------------------------------
    def chunk(self, controller: str, chunk: int, done: float) -> None:
        """Chunk ``chunk`` of ``controller`` has ``done`` trials' worth of work behind it."""
        with self.lock:
            key = (controller, chunk)
            # a worker's last report may arrive after its chunk's result: a written chunk is done
            if key not in self.written and done > self.partial.get(key, 0.0):
                self.partial[key] = done
                self._show()

    def chunk_done(self, controller: str, chunk: int, size: int) -> None:
        """Chunk ``chunk`` of ``controller`` (``size`` trials) is written."""
        with self.lock:
            self.partial.pop((controller, chunk), None)
            self.written.add((controller, chunk))
            self.done += size
            self._show()

    def close(self) -> None:
        with self.lock:
            if self.bar is not None:
                self.bar.close()
            elif self.next_line * LINE_STEP <= 1.0 and (self.done or self.partial):  # no 100 % line yet
                self._line(final=True)

    # --- display ---------------------------------------------------------------------------
    @property
    def ran(self) -> float:
        """Trials' worth of work done in this session (finished chunks and running ones)."""
        return self.done + sum(self.partial.values())

    def _show(self) -> None:
        ran = self.ran
        now = time.monotonic()
        if self.bar is not None:
            el = now - self.t0
            if el > 0:
                self.bar.set_postfix_str(f"{ran * self.steps_per_trial / el:.3g} trial-steps/s", refresh=False)
            self.bar.update(self.initial + ran - self.bar.n)  # redraws (the Ticker already throttles)
            return
        steps = (self.initial + ran) / self.total / LINE_STEP if self.total else math.inf
        if steps >= self.next_line - 1e-9 or now - self.last_line_t >= LINE_EVERY_S:
            self._line()
            self.next_line = math.floor(steps + 1e-9) + 1
            self.last_line_t = now

    def _line(self, final: bool = False) -> None:
        ran = self.ran
        el = time.monotonic() - self.t0
        rate = ran / el if el > 0 else 0.0
        left = (self.total - self.initial - ran) / rate if rate > 0 else math.inf
        n = self.initial + ran
        when = f"in {_duration(el)}" if final else f"{_duration(el)} elapsed, {_duration(left)} left"
        self._write(f"sweep: {n:.0f}/{self.total} trials ({100 * n / max(1, self.total):.0f} %), {rate:.3g} trial/s, "
                    f"{rate * self.steps_per_trial:.3g} trial-steps/s, {when}")

    def _write(self, text: str) -> None:
        if self.bar is not None:
            self.bar.write(text, file=self.stream)
        else:
            print(text, file=self.stream, flush=True)
