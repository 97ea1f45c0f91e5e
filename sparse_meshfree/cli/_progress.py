"""Progress bars of the long commands: true elapsed time and an ETA, on stderr, on terminals.

The meter is tqdm's (:meth:`tqdm.tqdm.format_meter`: percentage, bar, count, elapsed,
remaining time and rate, fitted to the terminal's width); :class:`ProgressBar` owns the
clock, so that the elapsed time counts from when the work starts (the bar is made right
before it, and the first update can come at ``done = 0``), and so that tests can give it
a fake clock. As tqdm does with ``disable=None``, nothing is drawn when the stream is not
a terminal: piped or redirected output carries the results only.
"""

from __future__ import annotations

import shutil
import sys
import time

from tqdm import tqdm

__all__ = ["ProgressBar"]


class ProgressBar:
    """``label  42%|████▏     | 1.2M/2.9M pairs [00:12<00:16, 98.1k pairs/s]`` on stderr.

    Parameters
    ----------
    label : str
        Shown before the bar (:meth:`update` can change it).
    total : float, optional
        Work units in all (:meth:`update` can set it).
    unit : str, optional
        Name of the work unit.
    stream : file, optional
        Default ``sys.stderr``. Nothing is drawn unless it is a terminal.
    clock : callable, optional
        Seconds, monotonic (default :func:`time.monotonic`); read when the bar is made,
        which is when the elapsed time starts.
    interval : float, optional
        Least seconds between two redraws.
    """

    def __init__(self, label: str = "", total: float | None = None, *, unit: str = "it",
                 stream=None, clock=time.monotonic, interval: float = 0.2):
        self.label = label
        self.total = total
        self.unit = unit
        self.stream = sys.stderr if stream is None else stream
        self.clock = clock
        self.interval = interval
        self.done = 0.0
        self.start = clock()
        self._drawn = None  # clock reading of the last redraw
        self.enabled = bool(getattr(self.stream, "isatty", lambda: False)())

    @property
    def elapsed(self) -> float:
        """Seconds since the bar was made."""
        return self.clock() - self.start

    def line(self, width: int | None = None) -> str:
        """The meter as it would be drawn now.

        Parameters
        ----------
        width : int, optional
            Characters (default: the terminal's width).

        Returns
        -------
        str
        """
        if width is None:
            width = shutil.get_terminal_size((100, 20)).columns
        total = self.total if self.total else None
        return tqdm.format_meter(n=min(self.done, total) if total else self.done, total=total,
                                 elapsed=self.elapsed, ncols=max(width - 1, 40),
                                 prefix=self.label, unit=f" {self.unit}", unit_scale=True)

    def update(self, done: float, total: float | None = None, label: str | None = None):
        """Set the work done (and the total, the label); redraw at most every ``interval``."""
        self.done = float(done)
        if total is not None:
            self.total = total
        if label is not None:
            self.label = label
        if not self.enabled:
            return
        now = self.clock()
        if self._drawn is None or now - self._drawn >= self.interval \
                or (self.total and self.done >= self.total):
            self._draw()
            self._drawn = now

    def _draw(self) -> None:
        self.stream.write("\r" + self.line() + "\x1b[K")
        self.stream.flush()

    def write(self, text: str, file=None) -> None:
        """Print ``text`` (on stdout by default) without garbling the bar, then redraw it."""
        out = sys.stdout if file is None else file
        if self.enabled:
            self.stream.write("\r\x1b[K")
            self.stream.flush()
        print(text, file=out, flush=True)
        if self.enabled and self._drawn is not None:
            self._draw()

    def close(self) -> None:
        """Draw the final state and end the line (the elapsed time stays on the screen)."""
        if self.enabled:
            self._draw()
            self.stream.write("\n")
            self.stream.flush()
            self.enabled = False

    def __enter__(self) -> ProgressBar:
        return self

    def __exit__(self, *exc) -> None:
        if exc[0] is None:
            self.close()
        elif self.enabled:  # interrupted: end the bar's line, keep the screen tidy
            self.stream.write("\n")
            self.stream.flush()
            self.enabled = False
