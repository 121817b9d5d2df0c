"""Pose files written as the poses come, each row flushed, so that a run stopped anywhere (Ctrl-C,
a kill, a source cut short) leaves a valid file of every pose solved before it.

"-": JSON lines on stdout, one object per frame; `.jsonl`: JSON lines in a file (valid line by
line even after a SIGKILL: each line is written whole); `.csv`: a header, then a row per frame;
`.json`: one document {"poses": [...], "luminaires_m": {...}, "stopped": ...}, its closing
written however the run ends short of a SIGKILL (the command turns SIGTERM into an exit that
closes it)."""

from __future__ import annotations

import csv
import json
import math
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TextIO

# Columns holding a list: a JSON array in a CSV cell.
LIST_COLUMNS = ("covariance_rad_m", "ros_covariance_m_rad", "luminaire_ids")
SUFFIXES = (".csv", ".json", ".jsonl")


@contextmanager
def signals_held() -> Iterator[None]:
    """SIGINT and SIGTERM held back, then handed to their handlers on leaving: a stop between a
    row's text and its count left a JSON file whose `poses_written` was one short of its rows
    (tests/cli/test_live.py, once in a slow tier on two workers), and one inside a row would cut
    it in two. Handlers are Python's, run in the main thread whatever thread the signal reached
    (masking it there would not do: the locator has a worker thread); elsewhere nothing is held."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    held = (signal.SIGINT, signal.SIGTERM)
    previous = {number: signal.signal(number, lambda got, _: caught.append(got)) for number in held}
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)
        for got in caught:
            handler = previous[signal.Signals(got)]
            if callable(handler):
                handler(got, None)
            elif handler == signal.SIG_DFL:
                signal.raise_signal(got)


def _finite(value):
    """JSON has no NaN: a missing number (also inside a list) is null."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, list):
        return [_finite(v) for v in value]
    return value


class PoseSink:
    """Rows (dicts of `io.pose_rows`'s columns) written to `path` one at a time (see the module)."""

    def __init__(self, path: str):
        self.path = path
        self.rows = 0
        self._columns: list[str] | None = None
        self._closed = False
        suffix = Path(path).suffix.lower()
        self.kind = "jsonl" if path == "-" else suffix.lstrip(".")
        if self.kind not in ("csv", "json", "jsonl"):
            raise ValueError(f"poses output {path!r}: expected -, .csv, .json or .jsonl")
        self._handle: TextIO = sys.stdout if path == "-" else open(path, "w", newline="")  # noqa: SIM115
        if self.kind == "json":
            self._handle.write('{"poses": [')
            self._handle.flush()

    def write(self, row: dict) -> None:
        with signals_held():
            self._write(row)

    def _write(self, row: dict) -> None:
        if self.kind == "csv":
            if self._columns is None:
                self._columns = list(row)
                csv.writer(self._handle).writerow(self._columns)
            cells = [json.dumps(row.get(c)) if c in LIST_COLUMNS else row.get(c, "") for c in self._columns]
            csv.writer(self._handle).writerow(cells)
        elif self.kind == "json":
            self._handle.write(("," if self.rows else "") + "\n" + json.dumps({k: _finite(v) for k, v in row.items()}))
        else:
            self._handle.write(json.dumps({k: _finite(v) for k, v in row.items()}) + "\n")
        self._handle.flush()
        self.rows += 1

    def close(self, summary: dict) -> None:
        """Ends the file: a JSON document gets `summary`'s keys after its poses (the luminaires,
        where and why the run stopped); the other kinds end at their last row."""
        if self._closed:
            return
        self._closed = True
        if self.kind == "json":
            tail = "".join(f", {json.dumps(key)}: {json.dumps(value)}" for key, value in summary.items())
            self._handle.write(f"\n]{tail}}}\n")
        self._handle.flush()
        if self._handle is not sys.stdout:
            self._handle.close()
