"""The status of a branch: running, complete, or failed with a reason.

A branch is ``running`` while it is traced (and when a run was killed, so that it
can be resumed), ``complete`` when it ended by a rule of the continuation (a bound,
``max_points``, a callback, ``max_folds``/``max_bps``; the ``END`` point says
which), and ``failed`` when it could not go on (the corrector did not converge at
the minimum step, the start did not converge), with the reason.

:class:`BranchStatus` is that value. It is also the string the HDF5 file stores
(``"running"``, ``"complete"``, ``"failed: <reason>"``), so it prints, compares
and is written as before, while code asks ``status.failed`` and
``status.reason`` instead of parsing the text::

    branch = continuation.trace(problem, u0, "gamma", params=p, bounds=(0, 1))
    if branch.status.failed:
        print("stopped early:", branch.status.reason)
"""

from __future__ import annotations

from typing import Literal

from .errors import StatusError

__all__ = ["BranchStatus", "StatusError"]

_FAILED = "failed: "


class BranchStatus(str):
    """``"running"``, ``"complete"`` or ``"failed: <reason>"``, with its parts as attributes.

    Use :attr:`RUNNING`, :attr:`COMPLETE` or :meth:`failure`, or build one from the
    stored text (``BranchStatus("failed: corrector did not converge ...")``); any other
    text raises :class:`StatusError`. Several failures joined with ``"; "`` (the two
    halves of :func:`continuation.trace_both`) are one failed status.
    """

    __slots__ = ()

    def __new__(cls, value: str = "running") -> "BranchStatus":
        if isinstance(value, BranchStatus):
            return value
        if not isinstance(value, str) or not (
            value in ("running", "complete") or (value.startswith(_FAILED) and len(value) > len(_FAILED))
        ):
            raise StatusError(f"a branch status is 'running', 'complete' or 'failed: <reason>', got {value!r}")
        return super().__new__(cls, value)

    @classmethod
    def failure(cls, reason: str) -> "BranchStatus":
        """A failed status with ``reason`` (a non-empty sentence saying why)."""
        reason = str(reason).strip()
        return cls(_FAILED + (reason or "no reason given"))

    @property
    def state(self) -> Literal["running", "complete", "failed"]:
        return "failed" if self.startswith(_FAILED) else str(self)  # type: ignore[return-value]

    @property
    def done(self) -> bool:
        """Whether the branch has ended (complete or failed)."""
        return self.state != "running"

    @property
    def failed(self) -> bool:
        return self.state == "failed"

    @property
    def reason(self) -> str | None:
        """Why a failed branch stopped, else ``None``."""
        return self[len(_FAILED):] if self.failed else None

    def __repr__(self) -> str:
        return f"BranchStatus({str(self)!r})"

    RUNNING: "BranchStatus"
    COMPLETE: "BranchStatus"


BranchStatus.RUNNING = BranchStatus("running")
BranchStatus.COMPLETE = BranchStatus("complete")
