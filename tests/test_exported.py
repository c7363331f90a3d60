"""Exported kernels (continuation.exported): a later process loads the step kernel's program
instead of tracing it, and computes the same branch to the bit."""

import os

import jax.numpy as jnp
import numpy as np
import pytest

import continuation as C
from continuation import exported
from continuation.kernels import kernels_for
from rodnet.scenes import bigon


@pytest.fixture
def store(tmp_path):
    before = exported.store_dir()
    exported.set_store(str(tmp_path / "exported"))
    yield tmp_path / "exported"
    exported.set_store(before)


def _bratu(traces, key):
    """Discretised Bratu problem u'' + lam exp(u) = 0 on (0, 1), u(0) = u(1) = 0, 7 interior
    points; ``traces`` grows by one each time the residual is traced."""
    n, h = 7, 1.0 / 8

    def residual(u, p):
        traces.append(1)  # runs at trace time only
        up = jnp.concatenate([jnp.zeros(1), u, jnp.zeros(1)])
        return (up[:-2] - 2 * up[1:-1] + up[2:]) / h**2 + p["lam"] * jnp.exp(u)

    return C.Problem(residual, n, {"lam": 0.0}, measures={"u_mid": lambda u, p: u[n // 2]}, kernel_key=key)


def _trace(problem):
    return C.trace(problem, np.zeros(7), "lam", bounds=(0.0, 4.0), max_points=40, ds=0.3, ds_max=0.5)


def _same_branch(a, b):
    assert len(a) == len(b)
    np.testing.assert_array_equal(a.u, b.u)
    np.testing.assert_array_equal(a.params["lam"], b.params["lam"])
    assert [(s.kind, s.params["lam"]) for s in a.specials()] == [(s.kind, s.params["lam"]) for s in b.specials()]


def test_a_stored_step_kernel_is_loaded_without_tracing_and_gives_the_same_branch(store):
    traces = []
    first = _trace(_bratu(traces, "bratu-7"))
    assert first.specials("fold"), "the Bratu branch folds near lam = 3.5"
    files = sorted(os.listdir(store))
    assert len(files) == 1 and files[0].startswith("step-lam-") and files[0].endswith(".jaxexport")
    n_traced = len(traces)
    assert n_traced > 0
    # a new problem object with the same key stands for a new process: its kernels start empty
    second = _trace(_bratu(traces, "bratu-7"))
    assert len(traces) == n_traced, "the step kernel was traced although its program was stored"
    _same_branch(first, second)
    assert sorted(os.listdir(store)) == files


def test_without_a_key_or_a_store_nothing_is_written(store):
    traces = []
    plain = _trace(_bratu(traces, None))
    assert not store.exists() or os.listdir(store) == []
    exported.set_store(None)
    _trace(_bratu(traces, "bratu-7"))
    assert not store.exists() or os.listdir(store) == []
    exported.set_store(str(store))
    stored = _trace(_bratu(traces, "bratu-7"))
    # the exported program and the plain jit compute the same branch
    np.testing.assert_allclose(stored.u, plain.u, rtol=0, atol=1e-12)


def test_a_damaged_file_is_replaced_by_a_new_export(store):
    traces = []
    first = _trace(_bratu(traces, "bratu-7"))
    (path,) = [store / f for f in os.listdir(store)]
    path.write_bytes(b"not an exported program")
    n_traced = len(traces)
    again = _trace(_bratu(traces, "bratu-7"))
    assert len(traces) > n_traced, "the damaged program must be exported again"
    _same_branch(first, again)
    assert path.read_bytes() != b"not an exported program"
    traces_before = len(traces)
    _trace(_bratu(traces, "bratu-7"))
    assert len(traces) == traces_before, "the rewritten file is read back"


def test_other_keys_and_other_shapes_are_other_programs(store):
    traces = []
    p7 = _bratu(traces, "bratu-7")
    _trace(p7)
    _trace(_bratu(traces, "bratu-7, another residual"))
    assert len(os.listdir(store)) == 2
    k = kernels_for(p7, "lam")
    z, z_longer = jnp.zeros(8), jnp.zeros(9)
    pfixed = {"lam": jnp.asarray(0.0)}
    paths = {k.step.path_for((z, z, pfixed), {"with_eigs": True}),
             k.step.path_for((z_longer, z_longer, pfixed), {"with_eigs": True}),
             k.step.path_for((z, z, pfixed), {"with_eigs": False}),
             k.step.path_for((z.astype(jnp.float32), z, pfixed), {"with_eigs": True})}
    assert len(paths) == 4


def test_source_digest_follows_the_files(tmp_path):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "a.py").write_text("x = 1\n")
    d1 = exported.source_digest(str(pkg))
    exported._DIGESTS.clear()
    (pkg / "a.py").write_text("x = 2\n")
    d2 = exported.source_digest(str(pkg))
    exported._DIGESTS.clear()
    (pkg / "notes.txt").write_text("not code")
    assert exported.source_digest(str(pkg)) == d2 != d1


def test_a_scene_key_names_its_whole_system():
    a, b = bigon(2.0).problem.kernel_key, bigon(2.0).problem.kernel_key
    assert isinstance(a, str) and a == b
    assert bigon(3.0).problem.kernel_key != a
    assert bigon(2.0, segments=8).problem.kernel_key != a
    assert C.Problem(lambda u, p: u, 1, {"lam": 0.0}).kernel_key is None
    with pytest.raises(C.ProblemError, match="kernel_key"):
        C.Problem(lambda u, p: u, 1, {"lam": 0.0}, kernel_key=3)


def test_a_kernel_that_cannot_be_exported_runs_as_the_plain_jit(store):
    """A host callback has no serialisable form: the step kernel then runs as jax.jit and
    nothing is stored."""
    import jax

    def cube_root_residual(u, p):
        cube = jax.pure_callback(lambda x: np.asarray(x) ** 3, jax.ShapeDtypeStruct(u.shape, u.dtype), u)
        return cube - p["lam"]

    prob = C.Problem(cube_root_residual, 1, {"lam": 1.0}, jacobian=lambda u, p: jnp.diag(3 * u**2),
                     kernel_key="callback")
    b = C.trace(prob, np.array([1.0]), "lam", bounds=(1.0, 2.0), max_points=20)
    np.testing.assert_allclose(b.u[:, 0], b.params["lam"] ** (1 / 3), rtol=1e-10)
    assert not store.exists() or os.listdir(store) == []
