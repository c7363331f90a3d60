"""Sweeps: many independent traces run in parallel, gathered into one HDF5 file by one writer.

A :class:`Task` is plain data -- a scene description (as
:func:`rodnet.scenes.scene_from_description` accepts and every branch
stores), the continued parameter and its range, other parameter values,
continuation options, optional branch switching and an optional locus of
one of the branch's special points. :func:`sweep` runs a list of tasks

* in this process (``workers=0``),
* in a pool of ``workers`` local processes (``multiprocessing`` *spawn*
  context: every worker starts a fresh interpreter and imports JAX itself,
  nothing is forked from a process that holds JAX's threads), or
* on a Dask distributed cluster (``scheduler="tcp://host:port"``),

and writes every result into ``path`` from this process alone (no worker
touches the file). Each task's branches are written whole and atomically
(:func:`continuation.store.save_branch`) as soon as its worker returns them.

Failures stay local: a task that raises, or whose worker process dies (a
kill, a crash, out of memory), is stored as failed -- its branch is written
with ``status = "failed: <why>"`` (without points if none came back) -- and
the sweep goes on; a local worker that died is replaced. On Dask the
scheduler itself reruns the task of a lost worker elsewhere (up to its
``allowed-failures``), and a task that keeps killing workers ends as
``failed: KilledWorker``. Dask workers import ``rodnet`` themselves: it must
be installed (or on ``PYTHONPATH``) where they run. The task list and
each task's result are kept in the file under ``/meta/sweep``
(:func:`continuation.store.write_file_attribute`), so running the same
sweep again skips the complete tasks and reruns only the others
(:func:`rerun_failed` does so from the file alone).

Compilation is paid once per worker process per problem *structure*: a
worker keeps its scenes (:func:`scene_for`), and tasks that differ only in
parameter values (``{"scene": "bigon", "w_over_t": 1.5}`` and
``{..., "w_over_t": 8}``) share one scene whose parameters are set per task.
JAX's persistent compilation cache (:mod:`rodnet`) lets a new worker load
what another already compiled.

Layout of ``/meta/sweep`` (JSON)::

    {"tasks":   {name: Task.to_json()},
     "results": {name: {"status", "branches": [names], "seconds", "worker",
                        "new_structure", "finished"}}}

Angles are radians in a :class:`Task` and in the file; the command line
(``rodnet sweep``) takes degrees.
"""

from __future__ import annotations

import collections
import dataclasses
import datetime
import json
import math
import multiprocessing as mp
import os
import queue
import socket
import time
import uuid
from collections.abc import Callable, Iterator, Mapping, Sequence
from multiprocessing.connection import wait
from typing import Any

import continuation as C
from continuation.join import join_halves
from continuation.store import list_branches, read_file_attribute, save_branch, write_file_attribute
from rodnet.errors import RodnetError
from rodnet.progress import SweepProgress
from rodnet.scenes.registry import scene_from_description
from rodnet.study import DEFAULT_OPTIONS, trace_tree

__all__ = [
    "Task",
    "TaskResult",
    "SweepError",
    "SweepReport",
    "SweepProgress",
    "sweep",
    "rerun_failed",
    "run_task",
    "scene_for",
    "stored_tasks",
]

META_KEY = "sweep"
SWITCH = ("none", "first", "all")


class SweepError(RodnetError, ValueError):
    """A task or sweep setting that cannot be used, or a file that does not fit the sweep."""


# -- tasks ----------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Task:
    """One independent trace of a sweep.

    Attributes:
        name: name of the primary branch in the file (children of a switch are
            ``<name>-<label>``, a locus ``<name>-<point>-locus``).
        scene: scene description, e.g. ``{"scene": "bigon", "w_over_t": 1.5, "segments": 4}``.
        param: the continued parameter.
        start, end: its range; the branch starts at ``start`` (radians for an angle).
        params: values of other parameters (override the description's).
        options: continuation options (override :data:`rodnet.study.DEFAULT_OPTIONS`).
        switch, depth: branch switching as in :func:`rodnet.study.trace_tree`.
        locus: ``None``, or ``{"point": "B1", "param2": "w_over_t", "start": lo,
            "end": hi, "options": {...}}``: the special point ``point`` of the
            primary branch followed in ``param2`` over ``[lo, hi]`` (both ways
            from the point, joined).
    """

    name: str
    scene: Mapping[str, Any]
    param: str
    start: float
    end: float
    params: Mapping[str, float] = dataclasses.field(default_factory=dict)
    options: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    switch: str = "none"
    depth: int = 1
    locus: Mapping[str, Any] | None = None

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name or "/" in self.name or self.name.startswith("."):
            raise SweepError(f"task name {self.name!r} is not a valid branch name (non-empty, no '/', not starting with '.')")
        if not isinstance(self.scene, Mapping) or "scene" not in self.scene:
            raise SweepError(f"task {self.name!r}: scene must be a description with a 'scene' entry, got {self.scene!r}")
        for what, v in (("start", self.start), ("end", self.end)):
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise SweepError(f"task {self.name!r}: {what} must be a finite number, got {v!r}")
        if self.start == self.end:
            raise SweepError(f"task {self.name!r}: start and end of {self.param} are equal ({self.start!r})")
        if self.switch not in SWITCH:
            raise SweepError(f"task {self.name!r}: switch must be one of {', '.join(SWITCH)}, got {self.switch!r}")
        if not isinstance(self.depth, int) or self.depth < 1:
            raise SweepError(f"task {self.name!r}: depth must be a positive integer, got {self.depth!r}")
        if self.locus is not None:
            missing = {"point", "param2", "start", "end"} - set(self.locus)
            if missing:
                raise SweepError(f"task {self.name!r}: locus needs point, param2, start and end; missing {sorted(missing)}")
        object.__setattr__(self, "scene", dict(self.scene))
        object.__setattr__(self, "params", {k: float(v) for k, v in self.params.items()})
        object.__setattr__(self, "options", dict(self.options))
        object.__setattr__(self, "start", float(self.start))
        object.__setattr__(self, "end", float(self.end))

    def to_json(self) -> dict:
        """A JSON-able dict (radians), the inverse of :meth:`from_json`."""
        d = dataclasses.asdict(self)
        d["scene"], d["params"], d["options"] = dict(self.scene), dict(self.params), dict(self.options)
        d["locus"] = None if self.locus is None else dict(self.locus)
        return d

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> Task:
        """A task from :meth:`to_json` (unknown keys refused)."""
        if not isinstance(d, Mapping):
            raise SweepError(f"a task must be a JSON object, got {type(d).__name__}")
        fields = {f.name for f in dataclasses.fields(cls)}
        unknown = set(d) - fields
        if unknown:
            raise SweepError(f"task {d.get('name', '?')!r} has unknown keys {sorted(unknown)}; valid keys: {', '.join(sorted(fields))}")
        try:
            return cls(**d)
        except TypeError as error:
            raise SweepError(f"task {d.get('name', '?')!r}: {error}") from None

    @property
    def branch_names(self) -> tuple[str, ...]:
        """Names the task is known to write (switched children are found when they are traced)."""
        names = [self.name]
        if self.locus is not None:
            names.append(f"{self.name}-{self.locus['point']}-locus")
        return tuple(names)


def validate(task: Task):
    """Build ``task``'s scene (cheap: nothing compiles) and check its names; returns the scene."""
    try:
        scene = scene_from_description(task.scene)
    except (RodnetError, C.ProblemError) as error:  # a description the scenes refuse
        raise SweepError(f"task {task.name!r}: {error}") from None
    problem = scene.problem
    for name in [task.param, *task.params] + ([task.locus["param2"]] if task.locus else []):
        if name not in problem.params:
            raise SweepError(f"task {task.name!r}: {name!r} is not a parameter of scene "
                             f"{task.scene['scene']!r}; it has: {', '.join(problem.params)}")
    try:
        C.ContinuationOptions(**{**DEFAULT_OPTIONS, **task.options})
        if task.locus:
            C.ContinuationOptions(**{**DEFAULT_OPTIONS, **task.locus.get("options", {})})
    except (TypeError, ValueError) as error:
        raise SweepError(f"task {task.name!r}: bad continuation options: {error}") from None
    return scene


# -- running one task (anywhere) --------------------------------------------------------------------
@dataclasses.dataclass
class TaskResult:
    """What a worker sends back: the task's branches (plain host data) and how it went.

    Attributes:
        name: the task name.
        status: ``"complete"`` or ``"failed: <why>"``.
        branches: the traced :class:`continuation.Branch` es (``problem=None``).
        seconds: wall time of the task in the worker.
        worker: ``"<host>:<pid>"`` of the process that ran it.
        new_structure: whether the worker built (and compiled) the problem
            structure for this task, i.e. it was the worker's first task of it.
    """

    name: str
    status: str
    branches: list = dataclasses.field(default_factory=list)
    seconds: float = 0.0
    worker: str = ""
    new_structure: bool = False


_STRUCTURES: dict = {}


def scene_for(description: Mapping[str, Any]):
    """``(scene, parameter values)`` for ``description``, sharing compiled kernels per structure.

    Entries of a description named like a parameter of its problem
    (``w_over_t`` of the bigon) are that parameter's default value, not part
    of the problem's structure: descriptions that differ only there share one
    scene (the first built in this process), and the returned values are to be
    passed as parameters. The returned scene has this description's own
    ``start`` and the shared ``problem``.

    Returns:
        ``(scene, values, shared_problem_was_new)``.
    """
    own = scene_from_description(description)
    problem = own.problem
    values = {k: float(problem.params[k]) for k in problem.params if k in problem.description}
    structure = {k: v for k, v in problem.description.items() if k not in problem.params}
    key = json.dumps([structure, sorted(problem.params), sorted(problem.measures)], sort_keys=True)
    new = key not in _STRUCTURES
    shared = _STRUCTURES.setdefault(key, own)
    if shared is own:
        return own, values, new
    return dataclasses.replace(own, problem=shared.problem), values, new


class _Reporter:
    """Per-point callback that forwards at most a few progress messages per second."""

    def __init__(self, task: str, send: Callable[[dict], None] | None, units: Mapping[str, str], period: float = 0.25):
        self.task, self.send, self.units, self.period, self.last = task, send, units, period, 0.0

    def __call__(self, branch, index):
        if self.send is None:
            return
        now = time.monotonic()
        if now - self.last < self.period:
            return
        self.last = now
        param = branch.param
        p = branch.point(index).params
        v = p[param]
        unit = "deg" if self.units.get(param, "") == "rad" else ""
        self.send({"event": "progress", "task": self.task, "branch": branch.name or self.task, "points": index + 1,
                   "param": param, "value": math.degrees(v) if unit else float(v), "unit": unit})


def _failure(error: BaseException) -> str:
    """``"failed: <Type>: <first line of the message>"``."""
    why = str(error).splitlines()[0] if str(error) else ""
    return f"failed: {type(error).__name__}: {why}" if why else f"failed: {type(error).__name__}"


def _worker_id() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def run_task(task: Task | Mapping[str, Any], send: Callable[[dict], None] | None = None) -> TaskResult:
    """Run one task here and return its branches (never raises for a failing task).

    Args:
        task: a :class:`Task` or its JSON.
        send: optional ``send(message)`` for progress messages (dicts of JSON types).
    """
    task = task if isinstance(task, Task) else Task.from_json(task)
    t0 = time.perf_counter()
    branches: list = []
    new = False
    own_description = None
    try:
        scene, values, new = scene_for(task.scene)
        own_description = dict(scene_from_description(task.scene).problem.description)
        problem = scene.problem
        report = _Reporter(task.name, send, problem.units)
        params = {**values, **task.params}
        branches = trace_tree(scene, task.param, task.start, task.end, name=task.name, switch=task.switch,
                              depth=task.depth, params=params, options={**DEFAULT_OPTIONS, **task.options},
                              progress=False, callback=report)
        if task.locus is not None and branches[0].status == "complete":
            loc = task.locus
            primary = branches[0]
            sp = primary.find(loc["point"])
            lo, hi = sorted((float(loc["start"]), float(loc["end"])))
            opts = {**DEFAULT_OPTIONS, **loc.get("options", {})}
            halves = [C.locus(primary, loc["point"], loc["param2"], bounds=(lo, hi), direction=d, callback=report,
                              **opts) for d in (1, -1)]
            joined = join_halves(halves[1], halves[0], name=f"{task.name}-{loc['point']}-locus")
            joined.parent, joined.parent_point = primary.name, sp.index
            branches.append(joined)
        status = "complete"
        bad = [b for b in branches if b.status != "complete"]
        if bad:
            status = f"failed: branch {bad[0].name} {bad[0].status}"
    except Exception as error:  # a task's failure is data, never the worker's end
        status = _failure(error)
    for br in branches:
        br.problem = None
        if own_description is not None:
            if "base" in br.description:
                br.description = {**br.description, "base": own_description}
            else:
                br.description = own_description
    return TaskResult(task.name, status, branches, time.perf_counter() - t0, _worker_id(), new)


# -- executors: each yields event dicts and finally ("result", TaskResult) ------------------------------
def _serial(tasks: Sequence[Task]) -> Iterator[tuple[str, Any]]:
    events: collections.deque = collections.deque()
    for task in tasks:
        yield "event", {"event": "started", "task": task.name, "worker": _worker_id()}
        result = run_task(task, events.append)
        while events:
            yield "event", events.popleft()
        yield "result", result


def _worker_main(conn) -> None:
    """Entry point of a local worker process: run the tasks sent through ``conn`` until ``None``.

    JAX is configured in the worker (float64, compilation cache, one BLAS thread): the
    worker imports this module to find this function, and importing ``rodnet.sweeps`` runs
    ``rodnet/__init__`` first.
    """
    while True:
        try:
            msg = conn.recv()
        except EOFError:
            return
        if msg is None:
            return
        conn.send(("event", {"event": "started", "task": msg["name"], "worker": _worker_id(), "pid": os.getpid()}))
        result = run_task(msg, lambda m: conn.send(("event", m)))
        conn.send(("result", result))


class _LocalPool:
    """``n`` spawned worker processes, one task each at a time; a dead worker loses only its task."""

    def __init__(self, n: int):
        self.ctx = mp.get_context("spawn")
        self.n = n
        self.workers: list = []  # [process, conn, task or None]

    def _start(self):
        parent, child = self.ctx.Pipe()
        proc = self.ctx.Process(target=_worker_main, args=(child,), daemon=True, name="rodnet-sweep-worker")
        proc.start()
        child.close()
        self.workers.append([proc, parent, None])

    def run(self, tasks: Sequence[Task]) -> Iterator[tuple[str, Any]]:
        pending = collections.deque(tasks)
        try:
            for _ in range(min(self.n, len(pending))):
                self._start()
            while pending or any(w[2] is not None for w in self.workers):
                for w in self.workers:
                    if w[2] is None and pending:
                        w[2] = pending.popleft()
                        w[1].send(w[2].to_json())
                busy = [w for w in self.workers if w[2] is not None]
                ready = set(wait([w[1] for w in busy] + [w[0].sentinel for w in busy], timeout=1.0))
                for w in busy:
                    proc, conn, task = w
                    dead = False
                    while conn in ready or conn.poll():
                        ready.discard(conn)
                        try:
                            kind, payload = conn.recv()
                        except (EOFError, OSError):
                            dead = True
                            break
                        yield kind, payload
                        if kind == "result":
                            w[2] = None
                            break
                    if w[2] is not None and (dead or (proc.sentinel in ready and not conn.poll())):
                        proc.join(timeout=5)
                        code = proc.exitcode
                        why = f"killed by signal {-code}" if code is not None and code < 0 else f"exit code {code}"
                        yield "result", TaskResult(task.name, f"failed: worker process died ({why})", [], 0.0,
                                                   f"{socket.gethostname()}:{proc.pid}")
                        conn.close()
                        self.workers.remove(w)
                        if pending:
                            self._start()
        finally:
            self.close()

    def close(self):
        for proc, conn, task in self.workers:
            if task is not None:  # interrupted mid-task: its result is not wanted any more
                proc.terminate()
                continue
            try:
                conn.send(None)
            except (OSError, ValueError):
                pass
        for proc, conn, _ in self.workers:
            proc.join(timeout=5)
            if proc.is_alive():
                proc.terminate()
                proc.join(timeout=5)
            conn.close()
        self.workers = []


def _dask_run(task_json: dict, topic: str) -> TaskResult:
    """Run a task on a Dask worker, forwarding progress as events of ``topic``.

    The worker imports ``rodnet.sweeps`` to find this function, which runs ``rodnet/__init__``
    (JAX configuration) first.
    """
    from distributed import get_worker  # Dask is optional: imported only on a Dask worker

    worker = get_worker()
    send = lambda m: worker.log_event(topic, m)  # noqa: E731
    send({"event": "started", "task": task_json["name"], "worker": _worker_id(), "pid": os.getpid(),
          "address": worker.address})
    return run_task(task_json, send)


def _dask(tasks: Sequence[Task], address: str, connect_timeout: float = 20.0) -> Iterator[tuple[str, Any]]:
    try:
        from distributed import Client  # Dask is optional: imported only for a Dask sweep
    except ImportError:
        raise SweepError("--scheduler needs dask.distributed; install rodnet[dask]") from None
    try:
        client = Client(address, timeout=connect_timeout)
    except (OSError, TimeoutError, ValueError) as error:
        raise SweepError(f"cannot connect to the Dask scheduler at {address} ({error})") from None
    topic = f"rodnet-sweep-{uuid.uuid4().hex[:12]}"
    inbox: queue.Queue = queue.Queue()
    try:
        client.subscribe_topic(topic, lambda event: inbox.put(event[1]))
        futures = {}
        for task in tasks:
            key = f"rodnet-sweep-{task.name}-{uuid.uuid4().hex[:8]}"
            futures[client.submit(_dask_run, task.to_json(), topic, key=key, pure=False)] = task
        while futures:
            done = [f for f in futures if f.done()]
            while not inbox.empty():
                yield "event", inbox.get()
            for fut in done:
                task = futures.pop(fut)
                try:
                    result = fut.result()
                except Exception as error:  # KilledWorker (the task killed workers repeatedly), lost data, ...
                    result = TaskResult(task.name, _failure(error))
                yield "result", result
            if not done:
                time.sleep(0.1)
        time.sleep(0.2)
        while not inbox.empty():
            yield "event", inbox.get()
    finally:
        try:
            client.unsubscribe_topic(topic)
        except Exception:
            pass
        client.close()


# -- the sweep -------------------------------------------------------------------------------------------
@dataclasses.dataclass
class SweepReport:
    """What :func:`sweep` did.

    Attributes:
        path: the file.
        results: ``{task name: TaskResult}`` of the tasks run now (branches included).
        skipped: names of tasks already complete in the file.
        seconds: wall time of the sweep.
    """

    path: str
    results: dict
    skipped: list
    seconds: float

    @property
    def failed(self) -> list[str]:
        return [k for k, r in self.results.items() if r.status != "complete"]


def _placeholder(task: Task, status: str):
    """A point-less branch standing for a task that sent nothing back, with its failure."""
    scene = validate(task)
    p = scene.problem
    return C.Branch(task.param, tuple(p.params), tuple(p.measures), p.n_unknowns, name=task.name,
                    description=p.description, units=p.units,
                    options={**task.options, "bounds": sorted([task.start, task.end])}, status=status)


def stored_tasks(path) -> tuple[list[Task], dict]:
    """The tasks and results recorded in ``path`` by earlier sweeps: ``(tasks, results)``."""
    meta = read_file_attribute(path, META_KEY, None)
    if meta is None:
        raise SweepError(f"{path} holds no sweep (no /meta/{META_KEY}); it was not written by rodnet sweep")
    return [Task.from_json(t) for t in meta.get("tasks", {}).values()], dict(meta.get("results", {}))


def _is_complete(results: Mapping, existing: set, name: str) -> bool:
    r = results.get(name)
    return bool(r) and r.get("status") == "complete" and all(b in existing for b in r.get("branches", []))


def sweep(
    tasks: Sequence[Task | Mapping[str, Any]],
    path,
    *,
    workers: int = 1,
    scheduler: str | None = None,
    force: bool = False,
    progress: bool | None = None,
    on_event: Callable[[dict], None] | None = None,
    connect_timeout: float = 20.0,
) -> SweepReport:
    """Run ``tasks`` in parallel and gather their branches into the HDF5 file ``path``.

    Args:
        tasks: :class:`Task` s (or their JSON), with distinct names.
        path: the branch file (created if missing; other branches in it are kept).
        workers: ``0`` runs the tasks in this process, one after another;
            ``N >= 1`` in ``N`` spawned local worker processes.
        scheduler: address of a Dask distributed scheduler (``"tcp://host:port"``);
            the tasks then run on its workers (``workers`` is ignored).
        force: rerun tasks that are already complete in the file too.
        progress: show the sweep's status line (default: when stderr is a terminal).
        on_event: ``on_event(event)`` for every event (``started``, ``progress``,
            ``done``; see :class:`rodnet.progress.SweepProgress`), e.g. a log.
        connect_timeout: seconds to wait for the Dask scheduler.

    A task already complete in ``path`` is skipped unless ``force``; a failed
    or missing one is run and replaces its old branches. A branch of the
    same name that no sweep wrote is never replaced without ``force``.

    Returns:
        A :class:`SweepReport`.
    """
    path = os.fspath(path)
    tasks = [t if isinstance(t, Task) else Task.from_json(t) for t in tasks]
    names = [t.name for t in tasks]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise SweepError(f"task names must be distinct; repeated: {', '.join(dup)}")
    if not (isinstance(workers, int) and workers >= 0):
        raise SweepError(f"workers must be a non-negative integer, got {workers!r}")
    for t in tasks:
        validate(t)
    t0 = time.perf_counter()
    exists = os.path.exists(path)
    existing = set(list_branches(path)) if exists else set()
    meta = (read_file_attribute(path, META_KEY, None) if exists else None) or {"tasks": {}, "results": {}}
    known, results = meta.setdefault("tasks", {}), meta.setdefault("results", {})
    owned = set(known) | {b for r in results.values() for b in r.get("branches", [])}
    todo, skipped = [], []
    for t in tasks:
        complete = _is_complete(results, existing, t.name)
        if complete and not force:
            if known.get(t.name) != json.loads(json.dumps(t.to_json())):
                raise SweepError(f"task {t.name!r} is complete in {path} with a different definition; "
                                 "pass --force to rerun it or give the task another name")
            skipped.append(t.name)
            continue
        foreign = [b for b in t.branch_names if b in existing and b not in owned]
        if foreign and not force:
            raise SweepError(f"{path} already has branch {foreign[0]!r}, not written by this sweep; "
                             "pass --force to replace it or rename the task")
        known[t.name] = json.loads(json.dumps(t.to_json()))
        results.pop(t.name, None)
        todo.append(t)
    write_file_attribute(path, META_KEY, meta)

    bar = SweepProgress(len(tasks), enabled=progress)
    bar.done = len(skipped)
    by_name = {t.name: t for t in tasks}

    def emit(event):
        bar(event)
        if on_event is not None:
            on_event(event)

    done: dict = {}
    if scheduler is not None:
        events = _dask(todo, scheduler, connect_timeout)
    elif workers == 0:
        events = _serial(todo)
    else:
        pool = _LocalPool(workers)
        events = pool.run(todo)
    try:
        for kind, payload in events:
            if kind == "event":
                emit(payload)
                continue
            result: TaskResult = payload
            task = by_name[result.name]
            stored = []
            for br in result.branches:
                save_branch(br, path, br.name, force=True)
                stored.append(br.name)
            if task.name not in stored:  # nothing (or not the primary) came back: mark it failed
                status = result.status if result.status != "complete" else "failed: no branch came back"
                save_branch(_placeholder(task, status), path, task.name, force=True)
                stored.insert(0, task.name)
            results[task.name] = {"status": result.status, "branches": stored, "seconds": result.seconds,
                                  "worker": result.worker, "new_structure": result.new_structure,
                                  "finished": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}
            write_file_attribute(path, META_KEY, meta)
            done[task.name] = result
            emit({"event": "done", "task": task.name, "status": result.status, "seconds": result.seconds,
                  "worker": result.worker})
    finally:
        bar.close()
        if hasattr(events, "close"):
            events.close()  # stops local workers / closes the Dask client on an interrupt
    return SweepReport(path, done, skipped, time.perf_counter() - t0)


def rerun_failed(path, **kwargs) -> SweepReport:
    """Rerun the tasks recorded in ``path`` that are not complete (failed, lost or never finished)."""
    tasks, _ = stored_tasks(path)
    return sweep(tasks, path, **kwargs)
