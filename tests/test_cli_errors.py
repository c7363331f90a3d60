"""Bad input at the command line: one clear line on stderr, exit status 2, no traceback, no clobbering."""

import subprocess
import sys

import h5py
import numpy as np
import pytest

import continuation as C
from engine_problems import S_CURVE_OPTIONS, s_curve


def run(*args, cwd=None):
    proc = subprocess.run([sys.executable, "-m", "rodnet.cli", *args], capture_output=True, text=True, cwd=cwd,
                          timeout=300)
    return proc.returncode, proc.stdout, proc.stderr


def assert_one_line_error(code, err, *needles):
    assert code == 2, err
    lines = [l for l in err.strip().splitlines() if l.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for needle in needles:
        assert needle in lines[0], lines[0]


@pytest.fixture(scope="module")
def good_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("cli") / "s.h5"
    b = C.trace(s_curve(), np.array([-1.5]), "lam", **S_CURVE_OPTIONS)
    C.save(b, path, "s")
    return path


@pytest.mark.parametrize("value, needle", [("0", "must be positive"), ("-2", "must be positive"),
                                           ("nan", "not a finite number"), ("inf", "not a finite number")])
def test_bad_w_over_t(tmp_path, value, needle):
    code, _, err = run("trace", "bigon", "--w-over-t", value, "--from", "1", "--to", "10", "--out",
                       str(tmp_path / "x.h5"))
    assert code == 2 and needle in err and "Traceback" not in err
    assert not (tmp_path / "x.h5").exists()


def test_info_missing_file(tmp_path):
    code, _, err = run("info", str(tmp_path / "nope.h5"))
    assert_one_line_error(code, err, "nope.h5", "does not exist")


def test_info_foreign_file(tmp_path):
    path = tmp_path / "foreign.h5"
    with h5py.File(path, "w") as f:
        f["data"] = np.arange(3)
    code, _, err = run("info", str(path))
    assert_one_line_error(code, err, "foreign.h5", "not a rodnet branch file")


def test_info_truncated_file(tmp_path, good_file):
    data = good_file.read_bytes()
    path = tmp_path / "cut.h5"
    path.write_bytes(data[: len(data) // 2])
    code, _, err = run("info", str(path))
    assert_one_line_error(code, err, "cut.h5")


def test_info_text_file(tmp_path):
    path = tmp_path / "notes.h5"
    path.write_text("not hdf5")
    code, _, err = run("info", str(path))
    assert_one_line_error(code, err, "notes.h5")


def test_missing_branch(tmp_path, good_file):
    code, _, err = run("render", str(good_file), "--branch", "nope", "--at", "lam=0", "--out", str(tmp_path / "r.png"))
    assert_one_line_error(code, err, "nope", "s")
    code, _, err = run("plot", str(good_file), "--branch", "nope", "--x", "lam", "--y", "x", "--out",
                       str(tmp_path / "p.png"))
    assert_one_line_error(code, err, "nope")


def test_plot_and_no_clobber(tmp_path, good_file):
    out = tmp_path / "p.png"
    code, outp, err = run("plot", str(good_file), "--x", "lam", "--y", "x", "--out", str(out))
    assert code == 0, err
    size = out.stat().st_size
    assert size > 1000
    code, _, err = run("plot", str(good_file), "--x", "lam", "--y", "x", "--out", str(out))
    assert_one_line_error(code, err, "exists", "--force")
    assert out.stat().st_size == size
    code, _, err = run("plot", str(good_file), "--x", "lam", "--y", "nosuch", "--out", str(tmp_path / "q.png"))
    assert_one_line_error(code, err, "nosuch")


def test_info_text_and_json(good_file):
    code, out, err = run("info", str(good_file))
    assert code == 0, err
    assert "s: " in out and "F1" in out and "F2" in out
    code, out, err = run("info", str(good_file), "--json")
    import json

    data = json.loads(out)
    (b,) = data["branches"]
    assert b["name"] == "s" and b["points"] > 50 and b["status"] == "complete"
    folds = [s for s in b["special"] if s["kind"] == "fold"]
    assert len(folds) == 2
    assert folds[0]["params"]["lam"] == pytest.approx(2 / (3 * 3**0.5), abs=1e-7)


@pytest.mark.parametrize("extra", [[], ["--json"]])
def test_info_into_a_closed_pipe_exits_quietly(good_file, extra):
    """`rodnet info f.h5 | head -1`: the reader goes away before rodnet writes; no traceback, status 0."""
    proc = subprocess.Popen([sys.executable, "-m", "rodnet.cli", "info", str(good_file), *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    proc.stdout.close()  # before the interpreter has even imported rodnet
    err = proc.stderr.read()
    assert proc.wait(timeout=300) == 0, err
    assert "Traceback" not in err and "BrokenPipe" not in err, err


def test_out_of_range_angle_is_refused_with_the_range(tmp_path):
    code, _, err = run("trace", "bigon", "--from", "1", "--to", "400", "--out", str(tmp_path / "x.h5"))
    assert_one_line_error(code, err, "gamma=400 deg", "[0, 180] deg")
    assert not (tmp_path / "x.h5").exists()


def test_equal_ends_are_refused_in_degrees(tmp_path):
    code, _, err = run("trace", "bigon", "--from", "10", "--to", "10", "--out", str(tmp_path / "x.h5"))
    assert_one_line_error(code, err, "both 10 deg")
    assert "0.1745" not in err


def test_argparse_errors_are_one_line():
    code, _, err = run("trace", "bigon", "--from", "1")
    assert_one_line_error(code, err, "--to", "rodnet trace --help")
    code, _, err = run("trace", "bigon", "--from", "1", "--to", "2", "--out", "x.h5", "--switch", "some")
    assert_one_line_error(code, err, "--switch", "invalid choice")


def test_version_and_help_with_defaults():
    code, out, _ = run("--version")
    assert code == 0 and out.startswith("rodnet ") and out.split()[1][0].isdigit()
    code, out, _ = run("trace", "--help")
    assert code == 0
    flat = " ".join(out.split())
    assert "located branch point (default: none)" in flat  # --switch: help text and default
    assert "--depth DEPTH levels of branch switching (default: 1)" in flat
    code, out, _ = run("info", "--help")
    assert "one JSON object" in out
    code, out, _ = run("plot", "--help")
    flat = " ".join(out.split())
    assert "horizontal axis (default: gamma)" in flat and "vertical axis (default: alpha)" in flat


def test_render_at_a_value_outside_the_branch_is_refused(tmp_path, good_file):
    code, _, err = run("render", str(good_file), "--branch", "s", "--at", "lam=5", "--out", str(tmp_path / "r.png"))
    assert_one_line_error(code, err, "lam only in [-2, 2]")
    assert not (tmp_path / "r.png").exists()


def test_render_at_a_value_passed_several_times_says_which(tmp_path, good_file):
    # the S-curve passes lam = 0 three times (x = -1, 0, 1)
    code, _, err = run("render", str(good_file), "--branch", "s", "--at", "lam=0#2", "--out", str(tmp_path / "r.png"))
    assert "passes lam=0 3 times" in err and "using #2" in err, err
    code, _, err = run("render", str(good_file), "--branch", "s", "--at", "lam=0#4", "--out", str(tmp_path / "r.png"))
    assert_one_line_error(code, err, "passes lam=0 3 time(s)")


@pytest.mark.parametrize("args, needle", [
    (["--at", "0"], "gamma must lie in (0, 180) deg"),
    (["--at", "200"], "gamma must lie in (0, 180) deg"),
    (["--at", "60", "--singular", "-1"], "--singular -1"),
    (["--at", "60", "--a", "2.0"], "give both --a and --b"),
    (["--at", "60", "--w-over-t", "8", "--a", "2", "--b", "1"], "either --w-over-t or --a/--b"),
    (["--at", "60", "--connect-depth", "-1"], "--connect-depth -1"),
    (["--at", "60", "--connect-from", "70"], "--connect-from 70 deg"),
    (["--at", "60", "--connect-to", "50"], "--connect-to 50 deg"),
])
def test_discover_refuses_bad_input_before_computing(tmp_path, args, needle):
    code, _, err = run("discover", "ring", *args, "--out", str(tmp_path / "s.h5"))
    assert_one_line_error(code, err, needle)
    assert not (tmp_path / "s.h5").exists()



def test_discover_does_not_replace_state_branches(tmp_path):
    path = tmp_path / "t.h5"
    C.save(C.trace(s_curve(), np.array([-1.5]), "lam", **S_CURVE_OPTIONS), path, "state-1")
    code, _, err = run("discover", "ring", "--at", "60", "--out", str(path))
    assert_one_line_error(code, err, "already holds state-1", "--force")
    from continuation.store import list_branches

    assert list_branches(path) == ["state-1"]


def test_a_label_or_measure_the_branch_lacks_is_one_line(tmp_path, good_file, capsys):
    """``--at`` naming no special point and no measure of the branch: an error of input."""
    from rodnet.cli import main

    for at, needle in (("Q7", "no special point 'Q7'"), ("nosuch=1", "'nosuch' is neither a parameter nor a measure")):
        code = main(["render", str(good_file), "--branch", "s", "--at", at, "--out", str(tmp_path / "r.png")])
        err = capsys.readouterr().err
        assert_one_line_error(code, err, needle)
    assert not (tmp_path / "r.png").exists()
