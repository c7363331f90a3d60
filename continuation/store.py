"""HDF5 storage of branches: one file, many branches, appended point by point.

A branch file is written as a continuation runs: every accepted point is
appended and made durable before :meth:`BranchWriter.append` returns, so a run
killed at any moment (even by ``SIGKILL``) leaves a file that opens, holds every
point whose ``append`` returned, and can be resumed with :func:`open_for_resume`.

Layout (``format_version`` 1), for a branch of ``N`` points of a problem with
``n`` unknowns, ``P`` parameters, ``M`` measures and ``T`` test functions::

    /                     attrs: format="rodnet-branches", format_version=1 (int64),
                                 creator (e.g. "rodnet 0.1.0")
    /branches/            group, links in creation order
    /branches/<name>/     attrs: problem       JSON of Branch.description
                                 param         the continued parameter
                                 parent        parent branch name, "" if none
                                 parent_point  int64, row of the parent, -1 if none
                                 status        "running" | "complete" | "failed: <why>"
                                 options       JSON of Branch.options
                                 created       ISO 8601 time (UTC) of creation
                                 units         JSON {name: unit}
                                 param_names   JSON list (P,)
                                 measure_names JSON list (M,)
                                 test_names    JSON list (T,)
                                 n_unknowns    int64, n
                                 n_points      int64, N: the commit marker (see below)
                                 n_special     int64, rows of `special` committed
        u                 (N, n)      float64
        param/<p>         (N,)        float64, one per parameter, attr units ("rad" or "")
        measure/<m>       (N,)        float64, one per measure, attr units
        tangent           (N, n + 1)  float64
        step              (N,)        float64
        test/<t>          (N,)        float64, one per test name
        special           (K,) compound: index int64, kind S5 ("fold"|"bp"|"event"|"end"|"user"),
                          label and info (JSON) variable-length UTF-8 bytes,
                          multiplicity int32, one float64 field "param:<p>" per
                          parameter and "measure:<m>" per measure
        stability         (N,)        int8, number of unstable directions, -1 unknown
        checkpoint/0, /1  two slots, each the loop state written with one point (datasets as
                          given by the tracer, attr ``values``: JSON with ``n_points`` and
                          ``n_special``, the rows it covers); branch attr ``checkpoint_slot``
                          (int64, -1 none) names the slot last committed

    /meta/<key>           optional scalar UTF-8 JSON strings written by tools (e.g. the task
                          list of ``rodnet sweep`` under ``sweep``; :func:`write_file_attribute`)

All per-point datasets are chunked and resizable along their first axis.
Angles are stored in radians (``units="rad"``); the store converts nothing.

Durability and consistency:

* Every write (append, special point, stability, status) opens the file, writes,
  flushes and closes it, so no HDF5 handle stays open between points and a
  killed process leaves no half-written metadata cache behind.
* An append first grows and fills every per-point dataset, flushes the file, and
  only then rewrites the ``n_points`` attribute in place (the commit marker),
  then closes the file. ``special`` rows are committed the same way by
  ``n_special``.
* A reader therefore takes ``N = min(n_points, len of every per-point dataset)``
  and ignores rows beyond it (a kill between the two steps can leave some
  datasets one row longer than ``n_points``); :func:`open_for_resume` trims the
  datasets back to ``N`` before appending again.
* A new branch is built under a hidden name (``.incomplete-<name>``) and renamed
  to ``<name>`` in a second session once complete, so a kill during creation
  (or during :func:`save_branch`) never leaves a half-made branch under the
  real name, and ``force=True`` replaces an old branch only once the new one
  is complete. A new file is built under a temporary name and linked into
  place, so it never exists without its root attributes. Names beginning with
  ``"."`` are hidden from :func:`list_branches` and :func:`load`.
* A point written with a checkpoint (:meth:`BranchWriter.append`) fills the slot
  not named by ``checkpoint_slot`` in the same session, commits ``n_points`` and only
  then switches ``checkpoint_slot`` to it: a kill at any moment leaves one complete
  checkpoint. :func:`open_for_resume` trims the rows and special points written
  after it (a special point's row whose ``special`` entry was never committed, say)
  and hands it to :func:`continuation.continue_branch`, which repeats exactly what
  the killed run would have done next.
* HDF5 file locks serialise sessions between processes; a session that finds
  the file locked retries for :data:`LOCK_TIMEOUT` seconds.

Every problem with a file, and every call that cannot be honoured, raises
:class:`StoreError` with one sentence naming the file and what is wrong.
"""

from __future__ import annotations

import dataclasses
import datetime
import errno
import json
import math
import os
import time
import uuid
from collections.abc import Iterable
from importlib.metadata import version
from typing import Any

import h5py
import numpy as np

from .branch import SPECIAL_KINDS, Branch, Point, SpecialPoint
from .errors import StoreError
from .status import BranchStatus, StatusError

__all__ = [
    "StoreError",
    "BranchWriter",
    "save_branch",
    "load",
    "list_branches",
    "open_for_resume",
    "read_file_attribute",
    "write_file_attribute",
    "list_file_attributes",
    "delete_branch",
    "delete_file_attribute",
    "FORMAT",
    "FORMAT_VERSION",
    "LOCK_TIMEOUT",
]

FORMAT = "rodnet-branches"
FORMAT_VERSION = 1
#: Seconds a session waits for another process's HDF5 file lock before giving up.
LOCK_TIMEOUT = 10.0

_HIDDEN_PREFIX = "."
_INCOMPLETE_PREFIX = ".incomplete-"
_ROWS_1D = 256  # chunk length of (N,) datasets: 2 KiB of float64
_CHUNK_BYTES_2D = 32 * 1024  # target chunk size of (N, n) datasets
_KIND_DTYPE = "S5"  # longest kind: "event"
_STR_DTYPE = h5py.string_dtype("utf-8")
_REQUIRED_ATTRS = (
    "problem",
    "param",
    "parent",
    "parent_point",
    "status",
    "options",
    "created",
    "units",
    "param_names",
    "measure_names",
    "test_names",
    "n_unknowns",
)


def _creator() -> str:
    try:
        return f"rodnet {version('rodnet')}"
    except Exception:  # not installed (e.g. running from a source tree)
        return "rodnet (not installed)"


# -- small helpers -------------------------------------------------------------------


def _json_default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"object of type {type(obj).__name__} is not JSON serialisable")


def _to_json(value: Any, what: str, name: str) -> str:
    try:
        return json.dumps(value, default=_json_default)
    except (TypeError, ValueError) as error:
        raise StoreError(f"the {what} of branch {name!r} cannot be stored as JSON ({error})") from None


def _check_name(name) -> str:
    if not isinstance(name, str) or not name:
        raise StoreError(f"a branch needs a non-empty string name, got {name!r}")
    if "/" in name or "\0" in name or name.startswith(_HIDDEN_PREFIX):
        raise StoreError(
            f"branch name {name!r} is not valid; a name may not contain '/' or NUL or begin with '.'"
        )
    return name


def _check_status(status) -> BranchStatus:
    try:
        return BranchStatus(status)
    except StatusError:
        raise StoreError(f"branch status must be 'running', 'complete' or 'failed: <why>', got {status!r}") from None


def _check_names(names: Iterable[str], what: str) -> tuple[str, ...]:
    names = tuple(names)
    for n in names:
        if not isinstance(n, str) or not n or "/" in n or n in (".", ".."):
            raise StoreError(f"{what} name {n!r} cannot be stored; names must be non-empty and contain no '/'")
    if len(set(names)) != len(names):
        raise StoreError(f"{what} names are not unique: {list(names)}")
    return names


def _rows_2d(ncols: int) -> int:
    return int(min(_ROWS_1D, max(1, _CHUNK_BYTES_2D // (8 * ncols))))


def _h5_reason(error: BaseException) -> str:
    msg = str(error).strip()
    for prefix in ("Unable to synchronously open file (", "Unable to open file ("):
        if msg.startswith(prefix) and msg.endswith(")"):
            return msg[len(prefix) : -1]
    return msg or type(error).__name__


def _has_hdf5_signature(path: str) -> bool:
    """The HDF5 signature sits at byte 0, 512, 1024, 2048, ... (after a user block)."""
    sig = b"\x89HDF\r\n\x1a\n"
    size = os.path.getsize(path)
    with open(path, "rb") as fh:
        offset = 0
        while offset + 8 <= size:
            fh.seek(offset)
            if fh.read(8) == sig:
                return True
            offset = 512 if offset == 0 else 2 * offset
    return False


def _open(path: str, mode: str) -> h5py.File:
    """Open an existing rodnet file (``mode`` ``"r"`` or ``"r+"``) or raise StoreError."""
    if not os.path.exists(path):
        raise StoreError(f"{path} does not exist")
    if os.path.isdir(path):
        raise StoreError(f"{path} is a directory, not a rodnet branch file")
    try:
        size = os.path.getsize(path)
        signed = _has_hdf5_signature(path)
    except PermissionError:
        raise StoreError(f"{path} cannot be read (permission denied)") from None
    except OSError as error:
        raise StoreError(f"{path} cannot be read ({error.strerror or error})") from None
    if size == 0:
        raise StoreError(f"{path} is empty (0 bytes); a rodnet branch file is an HDF5 file written by rodnet")
    if not signed:
        raise StoreError(
            f"{path} is not an HDF5 file (no HDF5 signature); a rodnet branch file is an HDF5 file written by rodnet"
        )
    deadline = time.monotonic() + LOCK_TIMEOUT
    delay = 0.002
    while True:
        try:
            f = h5py.File(path, mode)
            break
        except BlockingIOError:
            if time.monotonic() > deadline:
                raise StoreError(
                    f"{path} is locked by another process that has it open (for over {LOCK_TIMEOUT:g} s); "
                    "close it there and try again"
                ) from None
            time.sleep(delay)
            delay = min(2 * delay, 0.05)
        except PermissionError:
            how = "for writing" if mode != "r" else "for reading"
            raise StoreError(f"{path} cannot be opened {how} (permission denied)") from None
        except (OSError, RuntimeError, ValueError) as error:
            raise StoreError(f"{path} is truncated or corrupt (HDF5 could not open it: {_h5_reason(error)})") from None
    try:
        _check_root(f, path)
    except BaseException:
        f.close()
        raise
    return f


def _check_root(f: h5py.File, path: str) -> None:
    try:
        fmt = f.attrs.get("format")
        version = f.attrs.get("format_version")
        has_branches = isinstance(f.get("branches"), h5py.Group)
    except Exception as error:
        raise StoreError(f"{path} is truncated or corrupt (HDF5 could not read its root: {_h5_reason(error)})") from None
    if isinstance(fmt, bytes):
        fmt = fmt.decode("utf-8", "replace")
    if fmt != FORMAT:
        found = "no format attribute" if fmt is None else f"format attribute {fmt!r}"
        raise StoreError(
            f"{path} is not a rodnet branch file ({found}, expected {FORMAT!r}); it may be another program's HDF5 file"
        )
    try:
        version = int(version)
    except (TypeError, ValueError):
        raise StoreError(
            f"{path} has no valid format_version attribute (found {version!r}); a rodnet branch file has format_version "
            f"{FORMAT_VERSION}"
        ) from None
    if version != FORMAT_VERSION:
        newer = "a newer" if version > FORMAT_VERSION else "an unknown"
        raise StoreError(
            f"{path} has format_version {version}, written by {newer} rodnet; this rodnet reads format_version "
            f"{FORMAT_VERSION}"
        )
    if not has_branches:
        raise StoreError(f"{path} is a rodnet branch file without its /branches group; it is corrupt")


def _visible(branches: h5py.Group) -> list[str]:
    return [k for k in branches.keys() if not k.startswith(_HIDDEN_PREFIX)]


def _no_branch(path: str, name: str, branches: h5py.Group) -> StoreError:
    names = _visible(branches)
    have = f"it has: {', '.join(names)}" if names else "it has no branches"
    return StoreError(f"{path} has no branch {name!r}; {have}")


def _create_file(path: str) -> None:
    """Create an empty rodnet file at ``path`` atomically (no-op if one appears meanwhile)."""
    directory = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(directory):
        raise StoreError(f"cannot create {path}: directory {directory} does not exist")
    tmp = os.path.join(directory, f".{os.path.basename(path)}.{uuid.uuid4().hex[:12]}.tmp")
    try:
        with h5py.File(tmp, "w", track_order=True) as f:
            f.attrs["format"] = FORMAT
            f.attrs["format_version"] = np.int64(FORMAT_VERSION)
            f.attrs["creator"] = _creator()
            f.create_group("branches", track_order=True)
        try:
            os.link(tmp, path)  # atomic, and never replaces a file that appeared meanwhile
        except FileExistsError:
            pass
        except OSError as error:
            if error.errno not in (errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EXDEV, errno.EMLINK):
                raise
            if not os.path.exists(path):  # file system without hard links
                os.replace(tmp, path)
    except PermissionError:
        raise StoreError(f"cannot create {path} (permission denied)") from None
    except OSError as error:
        raise StoreError(f"cannot create {path} ({_h5_reason(error)})") from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


# -- branch metadata -------------------------------------------------------------------


@dataclasses.dataclass
class _Meta:
    """Validated, encoded metadata of a branch."""

    param: str
    param_names: tuple[str, ...]
    measure_names: tuple[str, ...]
    test_names: tuple[str, ...]
    n_unknowns: int
    problem_json: str
    options_json: str
    units: dict[str, str]
    units_json: str
    parent: str
    parent_point: int
    status: str

    @classmethod
    def of(cls, branch: Branch, name: str) -> _Meta:
        if not isinstance(branch, Branch):
            raise StoreError(f"branch {name!r}: expected a continuation.Branch, got {type(branch).__name__}")
        n = int(branch.n_unknowns)
        if n < 1:
            raise StoreError(f"branch {name!r} has {n} unknowns; a stored branch needs at least one")
        param_names = _check_names(branch.param_names, "parameter")
        measure_names = _check_names(branch.measure_names, "measure")
        test_names = _check_names(branch.test_names, "test function")
        units = {str(k): str(v) for k, v in branch.units.items()}
        parent = "" if branch.parent is None else str(branch.parent)
        return cls(
            param=str(branch.param),
            param_names=param_names,
            measure_names=measure_names,
            test_names=test_names,
            n_unknowns=n,
            problem_json=_to_json(dict(branch.description), "description", name),
            options_json=_to_json(dict(branch.options), "options", name),
            units=units,
            units_json=_to_json(units, "units", name),
            parent=parent,
            parent_point=int(branch.parent_point),
            status=_check_status(branch.status),
        )

    def special_dtype(self) -> np.dtype:
        return _special_dtype(self.param_names, self.measure_names)

    def write_attrs(self, g: h5py.Group, *, created: str | None) -> None:
        a = g.attrs
        a["problem"] = self.problem_json
        a["param"] = self.param
        a["parent"] = self.parent
        a["parent_point"] = np.int64(self.parent_point)
        a["status"] = str(self.status)
        a["options"] = self.options_json
        if created is not None:
            a["created"] = created
        a["units"] = self.units_json
        a["param_names"] = json.dumps(list(self.param_names))
        a["measure_names"] = json.dumps(list(self.measure_names))
        a["test_names"] = json.dumps(list(self.test_names))
        a["n_unknowns"] = np.int64(self.n_unknowns)


def _special_dtype(param_names, measure_names) -> np.dtype:
    fields = [
        ("index", "<i8"),
        ("kind", _KIND_DTYPE),
        ("label", _STR_DTYPE),
        ("multiplicity", "<i4"),
        ("info", _STR_DTYPE),
    ]
    fields += [(f"param:{p}", "<f8") for p in param_names]
    fields += [(f"measure:{m}", "<f8") for m in measure_names]
    return np.dtype(fields)


def _point_rows(meta: _Meta, points: list[Point], name: str) -> dict[str, np.ndarray]:
    """Per-point datasets of ``points``: ``{dataset path: (len(points), ...) array}``."""
    n = meta.n_unknowns
    k = len(points)
    rows: dict[str, np.ndarray] = {
        "u": np.empty((k, n), np.float64),
        "tangent": np.empty((k, n + 1), np.float64),
        "step": np.empty((k,), np.float64),
        "stability": np.empty((k,), np.int8),
    }
    for p in meta.param_names:
        rows[f"param/{p}"] = np.empty((k,), np.float64)
    for m in meta.measure_names:
        rows[f"measure/{m}"] = np.empty((k,), np.float64)
    for t in meta.test_names:
        rows[f"test/{t}"] = np.empty((k,), np.float64)
    for i, pt in enumerate(points):
        if not isinstance(pt, Point):
            raise StoreError(f"branch {name!r}: expected a continuation.Point, got {type(pt).__name__}")
        u = np.asarray(pt.u, dtype=np.float64)
        tangent = np.asarray(pt.tangent, dtype=np.float64)
        if u.shape != (n,):
            raise StoreError(f"branch {name!r} has {n} unknowns but a point has u of shape {u.shape}")
        if tangent.shape != (n + 1,):
            raise StoreError(f"branch {name!r} needs tangents of shape ({n + 1},) but a point has {tangent.shape}")
        stability = int(pt.stability)
        if not -1 <= stability <= 127:
            raise StoreError(f"branch {name!r}: stability must be -1 (unknown) or 0..127, got {stability}")
        rows["u"][i] = u
        rows["tangent"][i] = tangent
        rows["step"][i] = float(pt.step)
        rows["stability"][i] = stability
        for group, names, values in (
            ("param", meta.param_names, pt.params),
            ("measure", meta.measure_names, pt.measures),
        ):
            for key in names:
                try:
                    rows[f"{group}/{key}"][i] = float(values[key])
                except KeyError:
                    raise StoreError(f"branch {name!r}: a point has no value for {group} {key!r}") from None
        for t in meta.test_names:
            rows[f"test/{t}"][i] = float(pt.tests.get(t, math.nan))
    return rows


def _special_rows(meta: _Meta, specials: list[SpecialPoint], name: str) -> np.ndarray:
    dtype = meta.special_dtype()
    out = np.zeros(len(specials), dtype=dtype)
    for i, sp in enumerate(specials):
        if not isinstance(sp, SpecialPoint):
            raise StoreError(f"branch {name!r}: expected a continuation.SpecialPoint, got {type(sp).__name__}")
        if sp.kind not in SPECIAL_KINDS:
            raise StoreError(f"branch {name!r}: special point kind must be one of {SPECIAL_KINDS}, got {sp.kind!r}")
        index = int(sp.index)
        if index < 0:
            raise StoreError(f"branch {name!r}: special point {sp.label!r} has negative row index {index}")
        for group, names, values in (
            ("param", meta.param_names, sp.params),
            ("measure", meta.measure_names, sp.measures),
        ):
            extra = set(values) - set(names)
            if extra:
                raise StoreError(
                    f"branch {name!r}: special point {sp.label!r} has values for unknown {group}s {sorted(extra)}; "
                    f"the branch has {group}s {list(names)}"
                )
            for key in names:
                out[i][f"{group}:{key}"] = float(values.get(key, math.nan))
        out[i]["index"] = index
        out[i]["kind"] = sp.kind.encode("ascii")
        out[i]["label"] = str(sp.label).encode("utf-8")
        out[i]["multiplicity"] = int(sp.multiplicity)
        out[i]["info"] = _to_json(dict(sp.info), f"info of special point {sp.label!r}", name).encode("utf-8")
    return out


def _create_point_dataset(g: h5py.Group, path: str, data: np.ndarray, units: str | None = None) -> None:
    if data.ndim == 2:
        chunks = (_rows_2d(data.shape[1]), data.shape[1])
        maxshape = (None, data.shape[1])
    else:
        chunks = (_ROWS_1D,)
        maxshape = (None,)
    fill = -1 if data.dtype == np.int8 else np.nan
    ds = g.create_dataset(path, data=data, maxshape=maxshape, chunks=chunks, fillvalue=fill)
    if units is not None:
        ds.attrs["units"] = units


def _create_datasets(g: h5py.Group, meta: _Meta, rows: dict[str, np.ndarray], specials: np.ndarray) -> None:
    for group in ("param", "measure", "test"):
        g.create_group(group, track_order=True)
    for path, data in rows.items():
        units = None
        if path.startswith(("param/", "measure/")):
            units = meta.units.get(path.split("/", 1)[1], "")
        _create_point_dataset(g, path, data, units)
    g.create_dataset("special", data=specials, maxshape=(None,), chunks=(64,))
    g.attrs["n_points"] = np.int64(len(rows["u"]))
    g.attrs["n_special"] = np.int64(len(specials))


def _append_row(g: h5py.Group, path: str, data: np.ndarray, n: int) -> None:
    """Grow dataset ``g[path]`` from ``n`` to ``n + 1`` rows and write ``data`` (shape ``(1, ...)``) as row ``n``.

    Uses h5py's low-level API: about 4x faster than ``ds.resize``/``ds[n] = ...``,
    which matters because an append touches every per-point dataset.
    """
    dsid = h5py.h5d.open(g.id, path.encode("utf-8"))
    try:
        shape = dsid.shape
        if shape[0] != n:
            raise StoreError(f"dataset {path} has {shape[0]} rows where {n} were expected")
        dsid.set_extent((n + 1,) + shape[1:])
        fspace = dsid.get_space()
        fspace.select_hyperslab((n,) + (0,) * (len(shape) - 1), data.shape)
        mspace = h5py.h5s.create_simple(data.shape)
        dsid.write(mspace, fspace, np.ascontiguousarray(data))
    finally:
        dsid.close()


def _per_point_paths(g: h5py.Group, meta_like) -> list[str]:
    paths = ["u", "tangent", "step", "stability"]
    paths += [f"param/{p}" for p in meta_like.param_names]
    paths += [f"measure/{m}" for m in meta_like.measure_names]
    paths += [f"test/{t}" for t in meta_like.test_names]
    return paths


def _committed(g: h5py.Group, paths: list[str]) -> int:
    """Rows every per-point dataset holds, capped by the ``n_points`` commit marker."""
    n = min(g[p].shape[0] for p in paths)
    if "n_points" in g.attrs:
        n = min(n, int(g.attrs["n_points"]))
    return max(n, 0)


def _committed_special(g: h5py.Group) -> int:
    n = g["special"].shape[0]
    if "n_special" in g.attrs:
        n = min(n, int(g.attrs["n_special"]))
    return max(n, 0)


_CHECKPOINT_GROUP = "checkpoint"


def _write_checkpoint_slot(g: h5py.Group, slot: int, checkpoint: dict) -> None:
    """Fill ``checkpoint/<slot>`` of branch group ``g`` (in place where shapes allow)."""
    cg = g.require_group(_CHECKPOINT_GROUP).require_group(str(slot))
    arrays = checkpoint["arrays"]
    present = set(cg.keys())
    for key in present - set(arrays):
        del cg[key]
    for key, value in arrays.items():
        arr = np.asarray(value, order="C")  # C-contiguous, a scalar kept 0-D (ascontiguousarray makes it 1-D)
        if key in present:
            # h5py's low-level API: a third of the high-level ``ds[()] = arr``, and a slot is
            # rewritten with every point (the same shapes each time)
            dsid = h5py.h5d.open(cg.id, key.encode("utf-8"))
            try:
                if dsid.shape == arr.shape and dsid.dtype == arr.dtype:
                    dsid.write(h5py.h5s.ALL, h5py.h5s.ALL, arr)
                    continue
            finally:
                dsid.close()
            del cg[key]
        cg.create_dataset(key, data=arr)
    cg.attrs["values"] = json.dumps(checkpoint["values"], default=_json_default)


def _read_checkpoint(g: h5py.Group) -> dict | None:
    """The committed checkpoint of branch group ``g`` (``None`` if it has none)."""
    slot = int(g.attrs.get("checkpoint_slot", -1))
    cg = g.get(f"{_CHECKPOINT_GROUP}/{slot}") if slot >= 0 else None
    if cg is None:
        return None
    return {"arrays": {k: cg[k][()] for k in cg.keys()}, "values": json.loads(_decode(cg.attrs["values"]))}


# -- writing ---------------------------------------------------------------------------


class BranchWriter:
    """Appends the points of one branch to ``/branches/<name>`` of an HDF5 file.

    Each method opens the file, writes, flushes and closes it before returning,
    so what it wrote survives the process being killed right afterwards (see
    the module docstring for the commit protocol). The writer does not modify
    ``branch_meta``: the caller appends to its in-memory :class:`Branch` itself.

    Arguments:
        path: the file. Created (with the root attributes) if it does not exist;
            if it exists it must be a rodnet branch file, and its other branches
            are kept.
        name: the branch name (non-empty, no ``"/"``, not beginning with ``"."``).
        branch_meta: a :class:`Branch` giving the attributes (``param``,
            ``param_names``, ``measure_names``, ``n_unknowns``, ``description``,
            ``options``, ``units``, ``parent``, ``parent_point``, ``status``,
            and ``test_names`` if already known). Its points are *not* written
            (use :func:`save_branch` for that).
        force: replace an existing branch of that name (only that branch; the
            old one stays until the new one is complete). Without it an
            existing name raises :class:`StoreError`.
        resume: reopen an existing branch and append after its committed
            points. Rows beyond the commit marker (left by a kill) are trimmed.
            ``param``, ``param_names``, ``measure_names``, ``n_unknowns`` and the
            description must match the stored branch; ``options``, ``units``,
            ``parent``, ``parent_point`` and ``status`` are rewritten from
            ``branch_meta``; ``created`` is kept.

    Raises:
        StoreError: the file is missing/foreign/corrupt/locked, the name exists
            (without ``force``) or is missing (with ``resume``), or the metadata
            does not fit.
    """

    #: :meth:`append` stores the tracer's checkpoints (see :func:`continuation.continue_branch`).
    takes_checkpoints = True

    def __init__(
        self,
        path,
        name: str,
        branch_meta: Branch,
        *,
        force: bool = False,
        resume: bool = False,
        _initial: Branch | None = None,
    ):
        self.path = os.fspath(path)
        self.name = _check_name(name)
        self._meta = _Meta.of(branch_meta, self.name)
        self._closed = False
        #: the checkpoint a resumed branch continues from (``None``: none stored)
        self.checkpoint: dict | None = None
        self._slot = -1
        if resume and force:
            raise StoreError(f"branch {name!r}: resume=True and force=True exclude each other")
        if resume:
            self._resume()
        else:
            self._create(_initial, force=force, created=getattr(_initial, "created", None))

    # -- sessions -----------------------------------------------------------------------
    def _session(self):
        if self._closed:
            raise StoreError(f"the writer of branch {self.name!r} in {self.path} is closed")
        return _open(self.path, "r+")

    def _group(self, f: h5py.File) -> h5py.Group:
        branches = f["branches"]
        if self.name not in branches:
            raise StoreError(
                f"branch {self.name!r} disappeared from {self.path} while it was being written "
                "(another process replaced or deleted it)"
            )
        return branches[self.name]

    def _create(self, initial: Branch | None, *, force: bool, created: str | None) -> None:
        meta, name, path = self._meta, self.name, self.path
        points = list(initial.points) if initial is not None else []
        specials = list(initial.special) if initial is not None else []
        rows = _point_rows(meta, points, name)  # validate everything before touching the file
        special_rows = _special_rows(meta, specials, name)
        labels = [s.label for s in specials]
        if len(set(labels)) != len(labels):
            raise StoreError(f"branch {name!r} has repeated special point labels: {labels}")
        if created is None:
            created = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
        if not os.path.exists(path):
            _create_file(path)
        hidden = _INCOMPLETE_PREFIX + name
        # Session 1: build the branch under a hidden name.
        with _open(path, "r+") as f:
            branches = f["branches"]
            if name in branches and not force:
                raise StoreError(f"branch {name!r} already exists in {path}; choose another name or pass force=True")
            try:
                if hidden in branches:
                    del branches[hidden]
                g = branches.create_group(hidden, track_order=True)
                meta.write_attrs(g, created=created)
                _create_datasets(g, meta, rows, special_rows)
            except StoreError:
                raise
            except Exception as error:
                raise StoreError(f"could not write branch {name!r} to {path} ({_h5_reason(error)})") from None
        # Session 2: publish it under its name (replacing the old one with force).
        with _open(path, "r+") as f:
            branches = f["branches"]
            if name in branches:
                if not force:
                    del branches[hidden]
                    raise StoreError(
                        f"branch {name!r} already exists in {path}; choose another name or pass force=True"
                    )
                del branches[name]
            branches.move(hidden, name)
        self._n = len(points)
        self._n_special = len(specials)
        self._labels = set(labels)

    def _resume(self) -> None:
        meta, name, path = self._meta, self.name, self.path
        with _open(path, "r+") as f:
            branches = f["branches"]
            if name not in branches:
                raise _no_branch(path, name, branches)
            g = branches[name]
            try:
                stored = _read_meta(g)
            except StoreError:
                raise
            except Exception as error:
                raise StoreError(f"branch {name!r} in {path} is corrupt ({_h5_reason(error)})") from None
            mine = dict(
                param=meta.param,
                param_names=list(meta.param_names),
                measure_names=list(meta.measure_names),
                n_unknowns=meta.n_unknowns,
            )
            for key, value in mine.items():
                if stored[key] != value:
                    raise StoreError(
                        f"cannot resume branch {name!r} in {path}: the stored branch has {key} {stored[key]!r} "
                        f"but the resumed one has {value!r}"
                    )
            if meta.problem_json != _decode(g.attrs["problem"]) and json.loads(meta.problem_json) != stored["problem"]:
                raise StoreError(
                    f"cannot resume branch {name!r} in {path}: it was traced for a different problem "
                    "(stored description differs); resume it with the stored problem or trace a new branch"
                )
            stored_tests = tuple(stored["test_names"])
            if stored_tests and meta.test_names and stored_tests != meta.test_names:
                raise StoreError(
                    f"cannot resume branch {name!r} in {path}: stored test functions {list(stored_tests)} "
                    f"differ from {list(meta.test_names)}"
                )
            meta.test_names = stored_tests or meta.test_names
            try:
                paths = _per_point_paths(g, _Names(stored["param_names"], stored["measure_names"], stored_tests))
                n = _committed(g, paths)
                k = _committed_special(g)
                stored_slot = int(g.attrs.get("checkpoint_slot", -1))
                checkpoint = _read_checkpoint(g) if stored["status"] == "running" else None
                if checkpoint is not None:
                    cn, ck = int(checkpoint["values"]["n_points"]), int(checkpoint["values"]["n_special"])
                    if cn <= n and ck <= k:
                        # rows and special points written after the checkpoint are written again
                        n, k = cn, ck
                    else:
                        checkpoint = None
                for p in paths:  # trim rows left beyond the commit marker by a kill
                    if g[p].shape[0] != n:
                        g[p].resize(n, axis=0)
                for t in meta.test_names:
                    if f"test/{t}" not in g:
                        _create_point_dataset(g, f"test/{t}", np.full((n,), np.nan))
                if g["special"].shape[0] != k:
                    g["special"].resize((k,))
                labels = {_decode(x) for x in g["special"]["label"][:k]} if k else set()
                meta.write_attrs(g, created=None)
                f.flush()
                g.attrs["n_points"] = np.int64(n)
                g.attrs["n_special"] = np.int64(k)
            except StoreError:
                raise
            except Exception as error:
                raise StoreError(f"could not reopen branch {name!r} in {path} ({_h5_reason(error)})") from None
        self._n = n
        self._n_special = k
        self._labels = labels
        self.checkpoint = checkpoint
        self._slot = stored_slot

    # -- public -------------------------------------------------------------------------
    @property
    def n_points(self) -> int:
        """Number of committed points of the branch in the file."""
        return self._n

    @property
    def n_special(self) -> int:
        """Number of committed special points of the branch in the file."""
        return self._n_special

    def append(self, point: Point, checkpoint: dict | None = None) -> int:
        """Append one point to every per-point dataset and commit it; returns its row index.

        The first point carrying ``tests`` fixes the branch's test names (as
        :meth:`Branch.append` does); earlier rows of those datasets hold NaN, and
        a later point missing a test stores NaN.

        ``checkpoint`` (``{"arrays": {name: array}, "values": {...}}``, from the
        tracer) is committed with the point: written to the free slot, then made
        current after ``n_points`` (see the module docstring).
        """
        meta = self._meta
        new_tests = ()
        if not meta.test_names and point.tests:
            new_tests = _check_names(tuple(point.tests), "test function")
            meta = dataclasses.replace(meta, test_names=new_tests)
        rows = _point_rows(meta, [point], self.name)
        with self._session() as f:
            try:
                g = self._group(f)
                n = self._n
                if "n_points" in g.attrs and int(g.attrs["n_points"]) != n:
                    raise StoreError(
                        f"branch {self.name!r} in {self.path} has {int(g.attrs['n_points'])} points but this writer "
                        f"wrote {n}; another process is writing the same branch"
                    )
                for t in new_tests:
                    if f"test/{t}" not in g:
                        _create_point_dataset(g, f"test/{t}", np.full((n,), np.nan))
                if new_tests:
                    g.attrs["test_names"] = json.dumps(list(new_tests))
                for p, data in rows.items():
                    _append_row(g, p, data, n)
                slot = 1 - self._slot if self._slot in (0, 1) else 0
                if checkpoint is not None:
                    _write_checkpoint_slot(g, slot, checkpoint)
                f.flush()  # all rows reach the file before the commit marker changes
                g.attrs.modify("n_points", np.int64(n + 1))
                if checkpoint is not None:
                    f.flush()
                    g.attrs["checkpoint_slot"] = np.int64(slot)
            except StoreError:
                raise
            except Exception as error:
                raise StoreError(
                    f"could not append a point to branch {self.name!r} in {self.path} ({_h5_reason(error)})"
                ) from None
        self._meta = meta
        self._n = n + 1
        if checkpoint is not None:
            self._slot = slot
        return n

    def add_special(self, sp: SpecialPoint) -> None:
        """Append one row to ``special`` and commit it (labels must be unique on the branch)."""
        if sp.label in self._labels:
            raise StoreError(f"branch {self.name!r} in {self.path} already has a special point {sp.label!r}")
        row = _special_rows(self._meta, [sp], self.name)
        with self._session() as f:
            try:
                g = self._group(f)
                ds = g["special"]
                k = self._n_special
                ds.resize((k + 1,))
                ds[k] = row[0]
                f.flush()
                g.attrs.modify("n_special", np.int64(k + 1))
            except StoreError:
                raise
            except Exception as error:
                raise StoreError(
                    f"could not add special point {sp.label!r} to branch {self.name!r} in {self.path} "
                    f"({_h5_reason(error)})"
                ) from None
        self._n_special += 1
        self._labels.add(sp.label)

    def set_stability(self, index: int, value: int) -> None:
        """Set ``stability[index]`` (``-1`` unknown, else the number of unstable directions)."""
        index, value = int(index), int(value)
        if not 0 <= index < self._n:
            raise StoreError(f"branch {self.name!r} in {self.path} has no point {index} (it has {self._n})")
        if not -1 <= value <= 127:
            raise StoreError(f"branch {self.name!r}: stability must be -1 (unknown) or 0..127, got {value}")
        with self._session() as f:
            try:
                self._group(f)["stability"][index] = np.int8(value)
            except StoreError:
                raise
            except Exception as error:
                raise StoreError(
                    f"could not set stability in branch {self.name!r} of {self.path} ({_h5_reason(error)})"
                ) from None

    def set_status(self, status: str) -> None:
        """Set the branch status: ``"running"``, ``"complete"`` or ``"failed: <why>"``."""
        status = _check_status(status)
        with self._session() as f:
            try:
                self._group(f).attrs["status"] = str(status)
            except StoreError:
                raise
            except Exception as error:
                raise StoreError(
                    f"could not set the status of branch {self.name!r} in {self.path} ({_h5_reason(error)})"
                ) from None
        self._meta.status = status

    def close(self) -> None:
        """Refuse further writes. The file itself is already closed after every write."""
        self._closed = True

    def __enter__(self) -> BranchWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"BranchWriter({self.path!r}, {self.name!r}, points={self._n}, closed={self._closed})"


@dataclasses.dataclass
class _Names:
    param_names: tuple[str, ...]
    measure_names: tuple[str, ...]
    test_names: tuple[str, ...]


def save_branch(branch: Branch, path, name: str | None = None, *, force: bool = False) -> str:
    """Write a whole in-memory branch to ``/branches/<name>`` of ``path``; returns the name.

    ``name`` defaults to ``branch.name``. The branch (points, special points,
    stability, status) is written in one session under a hidden name and then
    renamed, so it appears complete or not at all. An existing branch of that
    name raises :class:`StoreError` unless ``force`` (which replaces only it).
    """
    name = name if name is not None else branch.name
    if name is None:
        raise StoreError(f"cannot save to {os.fspath(path)}: the branch has no name; pass one")
    BranchWriter(path, name, branch, force=force, _initial=branch).close()
    return name


# -- reading ---------------------------------------------------------------------------


def _decode(x) -> str:
    return x.decode("utf-8") if isinstance(x, bytes) else str(x)


def _read_meta(g: h5py.Group) -> dict[str, Any]:
    a = g.attrs
    missing = [k for k in _REQUIRED_ATTRS if k not in a]
    if missing:
        raise StoreError(f"attributes {missing} are missing")
    return dict(
        problem=json.loads(_decode(a["problem"])),
        param=_decode(a["param"]),
        parent=_decode(a["parent"]),
        parent_point=int(a["parent_point"]),
        status=_decode(a["status"]),
        options=json.loads(_decode(a["options"])),
        created=_decode(a["created"]),
        units=json.loads(_decode(a["units"])),
        param_names=list(json.loads(_decode(a["param_names"]))),
        measure_names=list(json.loads(_decode(a["measure_names"]))),
        test_names=list(json.loads(_decode(a["test_names"]))),
        n_unknowns=int(a["n_unknowns"]),
    )


def _read_branch(g: h5py.Group, path: str, name: str) -> Branch:
    try:
        m = _read_meta(g)
        names = _Names(tuple(m["param_names"]), tuple(m["measure_names"]), tuple(m["test_names"]))
        paths = _per_point_paths(g, names)
        absent = [p for p in paths + ["special"] if p not in g]
        if absent:
            raise StoreError(f"datasets {absent} are missing")
        n = _committed(g, paths)
        data = {p: g[p][:n] for p in paths}
        k = _committed_special(g)
        special = g["special"][:k]
        branch = Branch(
            m["param"],
            names.param_names,
            names.measure_names,
            m["n_unknowns"],
            name=name,
            description=m["problem"],
            units=m["units"],
            options=m["options"],
            parent=m["parent"] or None,
            parent_point=m["parent_point"],
            status=_check_status(m["status"]),
            problem=None,
        )
        u, tangent = data["u"], data["tangent"]
        if u.shape[1:] != (branch.n_unknowns,) or tangent.shape[1:] != (branch.n_unknowns + 1,):
            raise StoreError(f"u has shape {u.shape} and tangent {tangent.shape} for {branch.n_unknowns} unknowns")
        par = {p: data[f"param/{p}"].tolist() for p in names.param_names}
        mea = {q: data[f"measure/{q}"].tolist() for q in names.measure_names}
        tst = {t: data[f"test/{t}"].tolist() for t in names.test_names}
        step = data["step"].tolist()
        stability = data["stability"].tolist()
        for i in range(n):
            branch.append(
                Point(
                    u=u[i].copy(),
                    params={p: v[i] for p, v in par.items()},
                    measures={q: v[i] for q, v in mea.items()},
                    tangent=tangent[i].copy(),
                    step=step[i],
                    tests={t: v[i] for t, v in tst.items()},
                    stability=int(stability[i]),
                )
            )
        branch.test_names = names.test_names
        for row in special:
            branch.add_special(
                SpecialPoint(
                    kind=_decode(row["kind"]),
                    label=_decode(row["label"]),
                    index=int(row["index"]),
                    params={p: float(row[f"param:{p}"]) for p in names.param_names},
                    measures={q: float(row[f"measure:{q}"]) for q in names.measure_names},
                    multiplicity=int(row["multiplicity"]),
                    info=json.loads(_decode(row["info"])),
                )
            )
        branch.created = m["created"]
        return branch
    except StoreError as error:
        raise StoreError(f"branch {name!r} in {path} is incomplete or corrupt: {error}") from None
    except Exception as error:
        raise StoreError(f"branch {name!r} in {path} is incomplete or corrupt ({_h5_reason(error)})") from None


def load(path, name: str | None = None) -> Branch | dict[str, Branch]:
    """Read branches back.

    Arguments:
        path: a rodnet branch file.
        name: the branch to read, or ``None`` for all of them.

    Returns:
        With ``name``, that :class:`Branch`; without, ``{name: Branch}`` in
        creation order. Each branch has its committed points (``N`` as defined in
        the module docstring), special points, ``status``, ``parent``
        (``None`` if stored as ``""``), ``options``, ``units``, ``description``,
        ``name`` set, ``problem=None`` and an extra attribute ``created`` (str).
        Arrays are bit-exact copies of what was written; JSON fields come back
        as JSON types (tuples become lists).

    Raises:
        StoreError: the file is missing, not HDF5, truncated, foreign, locked,
            has no branch ``name``, or a branch in it is corrupt.
    """
    path = os.fspath(path)
    with _open(path, "r") as f:
        branches = f["branches"]
        if name is not None:
            if not isinstance(name, str) or name not in _visible(branches):
                raise _no_branch(path, name, branches)
            return _read_branch(branches[name], path, name)
        return {k: _read_branch(branches[k], path, k) for k in _visible(branches)}


def list_branches(path) -> list[str]:
    """Names of the branches in ``path``, in creation order."""
    path = os.fspath(path)
    with _open(path, "r") as f:
        return _visible(f["branches"])


def open_for_resume(path, name: str) -> tuple[Branch, BranchWriter]:
    """Load branch ``name`` and return it with a writer that appends after its last point.

    Rows a killed writer left beyond the commit marker are trimmed, and so are
    the rows and special points written after the branch's last checkpoint, so
    the writer's next row index is ``len(branch)``; ``writer.checkpoint`` is that
    checkpoint (``None`` if the branch has none), for
    :func:`continuation.continue_branch`.
    """
    branch = load(path, name)
    writer = BranchWriter(path, name, branch, resume=True)
    if writer.n_points != len(branch) or writer.n_special != len(branch.special):
        branch = load(path, name)
    return branch, writer



_META_GROUP = "meta"


def read_file_attribute(path, key: str, default: Any = None) -> Any:
    """The JSON value stored under ``/meta/<key>`` of ``path`` (``default`` if absent).

    ``/meta`` holds what the tools that wrote the file need besides the
    branches, e.g. the task list of a ``rodnet sweep`` under ``"sweep"``: one
    scalar UTF-8 string dataset of JSON per key (no size limit, unlike an
    HDF5 attribute). Readers of the branches ignore it.
    """
    path = os.fspath(path)
    with _open(path, "r") as f:
        g = f.get(_META_GROUP)
        if not isinstance(g, h5py.Group) or key not in g:
            return default
        try:
            return json.loads(_decode(g[key][()]))
        except Exception as error:
            raise StoreError(f"/meta/{key} of {path} is not valid JSON ({_h5_reason(error)})") from None


def write_file_attribute(path, key: str, value: Any) -> None:
    """Store ``value`` as JSON under ``/meta/<key>`` of ``path`` (the file is created if missing),
    replacing what was there in one session."""
    path = os.fspath(path)
    if not isinstance(key, str) or not key or "/" in key:
        raise StoreError(f"a /meta key must be a non-empty string without '/', got {key!r}")
    text = _to_json(value, f"/meta/{key} entry", os.path.basename(path))
    if not os.path.exists(path):
        _create_file(path)
    with _open(path, "r+") as f:
        try:
            g = f.require_group(_META_GROUP)
            tmp = f".{key}.new"
            if tmp in g:
                del g[tmp]
            g.create_dataset(tmp, data=text, dtype=_STR_DTYPE)
            f.flush()
            if key in g:
                del g[key]
            g.move(tmp, key)
            f.flush()
        except Exception as error:
            raise StoreError(f"could not write /meta/{key} of {path} ({_h5_reason(error)})") from None


def list_file_attributes(path) -> list[str]:
    """The keys under ``/meta`` of ``path`` (see :func:`read_file_attribute`)."""
    path = os.fspath(path)
    with _open(path, "r") as f:
        g = f.get(_META_GROUP)
        if not isinstance(g, h5py.Group):
            return []
        return [k for k in g.keys() if not k.startswith(".")]


def delete_branch(path, name: str) -> bool:
    """Remove ``/branches/<name>`` from ``path`` (one session); returns whether it was there.

    The space it took stays in the file (HDF5 does not shrink a file in place).
    """
    return _delete(path, "branches", _check_name(name), f"branch {name!r}")


def delete_file_attribute(path, key: str) -> bool:
    """Remove ``/meta/<key>`` from ``path``; returns whether it was there."""
    return _delete(path, _META_GROUP, key, f"/meta/{key}")


def _delete(path, group: str, key: str, what: str) -> bool:
    """Remove ``/<group>/<key>`` from ``path`` in one session; whether it was there."""
    path = os.fspath(path)
    with _open(path, "r+") as f:
        g = f.get(group)
        if not isinstance(g, h5py.Group) or key not in g:
            return False
        try:
            del g[key]
            f.flush()
        except Exception as error:
            raise StoreError(f"could not delete {what} from {path} ({_h5_reason(error)})") from None
    return True
