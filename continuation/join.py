"""Tracing both halves of a branch that leaves a point in two directions."""

from __future__ import annotations

import dataclasses

from .branch import Branch
from .trace import BranchStart, trace

__all__ = ["trace_both", "join_halves"]


def join_halves(backward: Branch, forward: Branch, name: str | None = None) -> Branch:
    """One branch from two halves that start at the same point.

    The points are ``reversed(backward)`` followed by ``forward`` without its
    first point (the shared start; a half without points, one that could not
    start, contributes nothing); tangents of the backward half are negated
    so the whole branch has one orientation. Special points are relabelled in
    the joined order (``F1, F2, ...``, ``B1, ...``, ``E1, ...``; ends ``END1``, ``END2``).
    """
    out = Branch(forward.param, forward.param_names, forward.measure_names, forward.n_unknowns,
                 name=name or forward.name, description=forward.description, units=forward.units,
                 options=forward.options, parent=forward.parent, parent_point=forward.parent_point,
                 problem=forward.problem)
    nb = len(backward)
    for p in reversed(backward.points):
        out.append(dataclasses.replace(p, tangent=-p.tangent))
    # the halves share their first point; a half that could not start has none
    shift = nb - 1 if nb and len(forward) else 0
    for p in forward.points[1 if nb else 0:]:
        out.append(p)
    specials = [(nb - 1 - s.index, s) for s in backward.special] + [(shift + s.index, s) for s in forward.special]
    counters: dict[str, int] = {}
    prefix = {"fold": "F", "bp": "B", "event": "E", "end": "END", "user": "U"}
    for index, s in sorted(specials, key=lambda x: x[0]):
        counters[s.kind] = counters.get(s.kind, 0) + 1
        out.add_special(dataclasses.replace(s, index=index, label=f"{prefix[s.kind]}{counters[s.kind]}"))
    statuses = {backward.status, forward.status}
    out.status = "complete" if statuses == {"complete"} else "; ".join(sorted(s for s in statuses if s != "complete"))
    return out


def trace_both(problem, start: BranchStart, *, name: str | None = None, **kwargs) -> Branch:
    """Trace ``start`` in its direction and in the reverse one; return the joined branch."""
    forward = trace(problem, start, name=name, **kwargs)
    backward = trace(problem, start.reversed(), name=name, **kwargs)
    return join_halves(backward, forward, name=name)
