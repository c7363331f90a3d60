"""Progress displays: one status line, redrawn in place on a terminal and silent in pipes.

:class:`StatusLine` is the line itself (where it writes, whether it is on, how often it
redraws); :class:`BranchProgress` shows a branch's points as they are accepted (``rodnet
trace``, ``rodnet locus``), :class:`SweepProgress` a sweep's tasks (done, failed, and what
each running task has reached).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Mapping
from typing import Any, TextIO

__all__ = ["StatusLine", "BranchProgress", "SweepProgress", "REDRAW_INTERVAL"]

REDRAW_INTERVAL = 0.1
"""Seconds between two redraws of a status line (a forced redraw is drawn at once)."""


class StatusLine:
    """A status line on ``stream`` (default ``sys.stderr``).

    Attributes:
        stream: where the line is written.
        enabled: whether anything is written; by default only to a terminal
            (``stream.isatty()``), so pipes and log files stay clean.
    """

    def __init__(self, stream: TextIO | None = None, enabled: bool | None = None):
        self.stream = stream or sys.stderr
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self.last = 0.0

    def due(self, force: bool = False) -> bool:
        """Whether to redraw now: enabled, and ``force`` or :data:`REDRAW_INTERVAL` since the last redraw."""
        if not self.enabled:
            return False
        now = time.monotonic()
        if not force and now - self.last < REDRAW_INTERVAL:
            return False
        self.last = now
        return True

    def write(self, text: str) -> None:
        """Write ``text`` (``"\\r"`` returns to the line's start) and flush, if enabled."""
        if self.enabled:
            self.stream.write(text)
            self.stream.flush()


class BranchProgress(StatusLine):
    """The points of a branch being traced: its name, points, continued parameter (degrees for
    an angle, ``units == "rad"``) and last step; ``done`` ends the line with the branch's status.

    Called as the tracer's per-point callback, ``progress(branch, index)``.
    """

    def __init__(self, param: str, units: str, stream: TextIO | None = None, enabled: bool | None = None):
        super().__init__(stream, enabled)
        self.param = param
        self.units = units

    def __call__(self, branch, index: int) -> None:
        if not self.due():
            return
        p = branch.point(index)
        v = p.params[branch.param]
        if self.units == "rad":
            v = math.degrees(v)
        self.write(f"\r{branch.name or 'branch'}: {index + 1:5d} points  {self.param}={v:10.4f}  ds={p.step:.2e}   ")

    def done(self, branch) -> None:
        self.write(f"\r{branch.name}: {len(branch)} points, {branch.status}".ljust(70) + "\n")


class SweepProgress(StatusLine):
    """A sweep's tasks: ``sweep done/total done, failed failed | task [reached] ...``, each
    finished task's status printed on a line of its own above.

    Called with each event of the sweep (``{"event": "started" | "progress" | "done",
    "task": name, ...}``, see :func:`rodnet.sweeps.sweep`); the line is at most ``width``
    characters.
    """

    def __init__(self, total: int, stream: TextIO | None = None, enabled: bool | None = None, width: int = 150):
        super().__init__(stream, enabled)
        self.total, self.done, self.failed, self.width = total, 0, 0, width
        self.running: dict[str, str] = {}

    def __call__(self, event: Mapping[str, Any]) -> None:
        kind = event.get("event")
        if kind == "started":
            self.running[event["task"]] = "starting"
        elif kind == "progress":
            unit = " deg" if event.get("unit") == "deg" else ""
            self.running[event["task"]] = f"{event['points']} pts, {event['param']}={event['value']:.4g}{unit}"
        elif kind == "done":
            self.running.pop(event["task"], None)
            self.done += 1
            self.failed += 0 if event["status"] == "complete" else 1
            self.write("\r" + " " * self.width + "\r"
                       + f"{event['task']}: {event['status']} ({event['seconds']:.1f} s, {event['worker']})\n")
        self.draw(force=kind != "progress")

    def draw(self, force: bool = False) -> None:
        if not self.due(force):
            return
        running = "; ".join(f"{k} [{v}]" for k, v in self.running.items())
        line = f"sweep {self.done}/{self.total} done, {self.failed} failed" + (f" | {running}" if running else "")
        self.write("\r" + line[: self.width].ljust(self.width))

    def close(self) -> None:
        self.write("\n")
