"""Sweeps: tasks run in-process, in local worker processes and on a Dask cluster, one writer, reruns."""

import math
import os
import signal

import numpy as np
import pytest

from continuation.store import load, read_file_attribute
from rodnet.sweeps import SweepError, Task, stored_tasks, sweep

DEG = math.pi / 180
SCENE = {"scene": "bigon", "segments": 2, "steps": 4}
# Short ranges around B1 of the planar bigon (45.49, 12.55 and 3.30 deg at w/t = 2, 4, 8).
RANGES = {2.0: (44.0, 47.0), 4.0: (11.0, 14.0), 8.0: (2.0, 4.5)}
OPTIONS = {"ds": 0.1, "ds_max": 0.5}


def _tasks(ws=(2.0, 4.0, 8.0)):
    return [Task(name=f"w={w:g}", scene={**SCENE, "w_over_t": w}, param="gamma", start=RANGES[w][0] * DEG,
                 end=RANGES[w][1] * DEG, options=OPTIONS) for w in ws]


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    """The tasks run one after another in this process: the reference for every parallel run."""
    path = str(tmp_path_factory.mktemp("serial") / "serial.h5")
    report = sweep(_tasks(), path, workers=0)
    assert report.failed == [] and sorted(report.results) == ["w=2", "w=4", "w=8"]
    # one problem structure: built (and compiled) for the first task only, reused by the others
    assert [r.new_structure for r in report.results.values()] == [True, False, False]
    return load(path)


def _same(a, b, tol=1e-10):
    assert a.status == b.status == "complete"
    assert len(a) == len(b)
    np.testing.assert_allclose(a.u, b.u, rtol=0, atol=tol)
    np.testing.assert_allclose(a.params["gamma"], b.params["gamma"], rtol=0, atol=tol)
    assert [s.label for s in a.special] == [s.label for s in b.special]
    for x, y in zip(a.special, b.special):
        assert abs(x.params["gamma"] - y.params["gamma"]) <= tol


def test_serial_sweep_finds_b1_and_records_tasks(serial, tmp_path):
    # B1 of each w/t agrees with the lateral-buckling trend: it falls as w/t grows
    b1 = {k: br.find("B1").params["gamma"] / DEG for k, br in serial.items()}
    assert 44 < b1["w=2"] < 47 and 11 < b1["w=4"] < 14 and 2 < b1["w=8"] < 4.5
    # each branch keeps its own description (w/t), though one scene served all three tasks
    assert {br.description["w_over_t"] for br in serial.values()} == {2.0, 4.0, 8.0}
    assert all(br.params["w_over_t"][0] == br.description["w_over_t"] for br in serial.values())


def test_kill_a_worker_loses_only_its_task_and_the_rerun_restores_it(serial, tmp_path):
    path = str(tmp_path / "killed.h5")
    victim = "w=8"  # the last task: no task is left for a replacement worker (kept short)
    killed = []

    def on_event(event):
        if event["event"] == "started" and event["task"] == victim and not killed:
            os.kill(event["pid"], signal.SIGKILL)
            killed.append(event["pid"])

    report = sweep(_tasks(), path, workers=2, on_event=on_event)
    assert killed and report.failed == [victim]
    firsts = [r.worker for r in report.results.values() if r.new_structure]
    assert len(firsts) == len(set(firsts))  # at most one build of the structure per worker process
    assert "worker process died" in report.results[victim].status
    on_file = load(path)
    assert on_file[victim].status.startswith("failed: worker process died") and len(on_file[victim]) == 0
    for name in ("w=2", "w=4"):  # the other tasks ran on, in parallel workers, to the serial numbers
        _same(on_file[name], serial[name])
    _, results = stored_tasks(path)
    assert results[victim]["status"].startswith("failed")

    again = sweep(_tasks(), path, workers=0)  # the same sweep again: only the lost task runs
    assert sorted(again.skipped) == ["w=2", "w=4"] and list(again.results) == [victim]
    on_file = load(path)
    for name in serial:
        _same(on_file[name], serial[name])


def test_dask_cluster_through_the_command_line(serial, tmp_path, monkeypatch, capsys):
    distributed = pytest.importorskip("distributed")
    from rodnet.cli import main

    path = str(tmp_path / "dask.h5")
    tasks = tmp_path / "tasks.json"
    import json

    tasks.write_text(json.dumps([{"name": f"w={w:g}", "scene": {**SCENE, "w_over_t": w}, "param": "gamma",
                                  "from": RANGES[w][0], "to": RANGES[w][1], "options": OPTIONS}
                                 for w in (2.0, 4.0, 8.0)]))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([os.getcwd(), os.environ.get("PYTHONPATH", "")]))
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        code = main(["sweep", "--tasks", str(tasks), "--out", path, "--scheduler", cluster.scheduler_address])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "3 run, 0 skipped, 0 failed" in out
    on_file = load(path)
    for name in serial:
        _same(on_file[name], serial[name])
    results = read_file_attribute(path, "sweep")["results"]
    assert len({r["worker"] for r in results.values()}) >= 1 and all(r["status"] == "complete" for r in results.values())


def test_sweep_refuses_what_it_cannot_run(tmp_path):
    path = str(tmp_path / "x.h5")
    with pytest.raises(SweepError, match="distinct"):
        sweep(_tasks((2.0,)) * 2, path, workers=0)
    with pytest.raises(SweepError, match="not a parameter"):
        sweep([Task(name="t", scene=SCENE, param="beta", start=0.1, end=0.2)], path, workers=0)
    with pytest.raises(SweepError, match="unknown keys"):
        Task.from_json({"name": "t", "scene": SCENE, "param": "gamma", "start": 0.1, "end": 0.2, "colour": 1})
    with pytest.raises(SweepError, match="valid branch name"):
        Task(name="a/b", scene=SCENE, param="gamma", start=0.1, end=0.2)
    with pytest.raises(SweepError, match="cannot connect"):
        sweep(_tasks((2.0,)), path, scheduler="tcp://127.0.0.1:9", connect_timeout=2)


def test_cli_sweep_errors_are_one_line(tmp_path, capsys):
    from rodnet.cli import main

    assert main(["sweep", "bigon", "--over", "w_over_t=2,x", "--from", "1", "--to", "5", "--out",
                 str(tmp_path / "a.h5")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "'x' is not a number" in err
    assert main(["sweep", "--rerun-failed", "--out", str(tmp_path / "none.h5")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_progress_line_shows_every_running_task():
    import io

    from rodnet.sweeps import SweepProgress

    stream = io.StringIO()
    bar = SweepProgress(3, stream=stream, enabled=True, width=200)
    bar({"event": "started", "task": "a", "worker": "h:1"})
    bar({"event": "started", "task": "b", "worker": "h:2"})
    bar({"event": "progress", "task": "a", "branch": "a", "points": 12, "param": "gamma", "value": 45.5, "unit": "deg"})
    bar({"event": "done", "task": "b", "status": "failed: worker process died (killed by signal 9)", "seconds": 1.0,
         "worker": "h:2"})
    text = stream.getvalue()
    assert "b: failed: worker process died" in text
    last = text.rsplit("\r", 1)[-1]
    assert "sweep 1/3 done, 1 failed" in last and "a [12 pts, gamma=45.5 deg]" in last and "b [" not in last
    quiet = io.StringIO()
    SweepProgress(3, stream=quiet)({"event": "started", "task": "a", "worker": "h:1"})  # not a terminal: silent
    assert quiet.getvalue() == ""


def test_meta_entries_round_trip_and_leave_branches_alone(tmp_path):
    from continuation.store import StoreError, list_branches, write_file_attribute

    path = tmp_path / "m.h5"
    write_file_attribute(path, "sweep", {"tasks": {"a": 1}})
    write_file_attribute(path, "sweep", {"tasks": {"b": [2.5] * 20000}})  # replaced whole; no attribute size limit
    assert read_file_attribute(path, "sweep") == {"tasks": {"b": [2.5] * 20000}}
    assert read_file_attribute(path, "other", "absent") == "absent"
    assert list_branches(path) == []
    foreign = tmp_path / "f.h5"
    import h5py

    with h5py.File(foreign, "w") as f:
        f.attrs["x"] = 1
    with pytest.raises(StoreError, match="not a rodnet branch file"):
        write_file_attribute(foreign, "sweep", {})


@pytest.mark.slow
def test_locus_task_follows_b1_in_w_over_t(tmp_path):
    """A task with a locus: the planar branch at w/t = 4 and its B1 followed over w/t in [3, 5]."""
    task = Task(name="w=4", scene={**SCENE, "w_over_t": 4.0}, param="gamma", start=11.0 * DEG, end=14.0 * DEG,
                options=OPTIONS, locus={"point": "B1", "param2": "w_over_t", "start": 3.0, "end": 5.0})
    report = sweep([task], str(tmp_path / "l.h5"), workers=0)
    assert report.failed == []
    on_file = load(tmp_path / "l.h5")
    assert list(on_file) == ["w=4", "w=4-B1-locus"]
    loc = on_file["w=4-B1-locus"]
    w = loc.params["w_over_t"]
    assert loc.status == "complete" and w.min() == pytest.approx(3.0) and w.max() == pytest.approx(5.0)
    assert loc.description["base"]["w_over_t"] == 4.0
    g = loc.params["gamma"]
    assert np.all(np.diff(g[np.argsort(w)]) < 0)  # B1 falls as w/t grows
