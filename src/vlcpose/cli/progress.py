"""Progress of the command line's long steps, on stderr: at a terminal a bar redrawn on one line
(tqdm); elsewhere (a log, a pipe) a plain line at each tenth of the work; nothing when quiet."""

from __future__ import annotations

import sys
from typing import Any


class Progress:
    """A `progress(done, total)` callback for one step, named `label`; use it as a context manager
    so that a bar is closed (its line ended) however the step ends."""

    def __init__(self, label: str, quiet: bool = False, stream=None, unit: str = "frames"):
        self.label, self.quiet, self.unit = label, quiet, unit
        self.stream = sys.stderr if stream is None else stream
        self._bar: Any = None  # a tqdm bar, made on the first update
        self._tenths = 0

    def __call__(self, done: int, total: int) -> None:
        if self.quiet or total <= 0:
            return
        if self.stream.isatty():
            self._draw(done, total)
            return
        tenths = 10 * done // total
        if tenths > self._tenths:
            self._tenths = tenths
            print(f"{self.label}: {done}/{total} {self.unit} ({10 * tenths}%)", file=self.stream, flush=True)

    def _draw(self, done: int, total: int) -> None:
        if self._bar is None:
            from tqdm import tqdm

            self._bar = tqdm(
                total=total, desc=self.label, unit=self.unit.rstrip("s"), file=self.stream, dynamic_ncols=True
            )
        # A video's frame count is a hint that the frames read may exceed.
        self._bar.total = total
        self._bar.update(done - self._bar.n)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
