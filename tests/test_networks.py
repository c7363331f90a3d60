"""Pin and flexible joints, the hinged bigon arm, the linear beam model, networks from data.

Default tests compile three small problems (the 1- and 2-cell hinged arms, the bigon with
a flexible joint; two strips per cell, two segments per strip); the N_b = 1..5 table and
the gridshell trace are slow tests (benchmarks/networks.py prints the full numbers).
"""

import json
import math
from fractions import Fraction

import jax
import jax.numpy as jnp
import numpy as np
import pytest

jax.config.update("jax_enable_x64", True)

import continuation as C  # noqa: E402
from continuation.problem import Problem  # noqa: E402
from rodnet.beam_model import ASYMPTOTIC_RATIO, angle_ratios, angle_sequence, end_stiffness  # noqa: E402
from rodnet.integrate import Integrator  # noqa: E402
from rodnet.material import AspectRatio  # noqa: E402
from rodnet.network import (  # noqa: E402
    AngleLaw,
    Attach,
    Clamped,
    Flexible,
    Network,
    NetworkError,
    Node,
    Pin,
    Strip,
    register_angle_law,
)
from rodnet.scenes.bigon import planar_bigon_states  # noqa: E402
from rodnet.scenes.hinged_arm import hinged_arm, hinged_arm_network  # noqa: E402
from rodnet.shooting import Shooting  # noqa: E402

MAT = AspectRatio("w_over_t")


# ----------------------------------------------------------------------------- counts, data
def test_hinged_arm_counts_are_the_papers():
    """Appendix: clamped end 14/14, interior pin joint 32/32, right end 18/18."""
    net = hinged_arm_network(4, MAT)
    counts = [(c["kind"], c["ends"], c["unknowns"], c["conditions"]) for c in net.counts()]
    assert counts == [("clamped", 2, 14, 14)] + [("pin", 4, 32, 32)] * 3 + [("pin", 2, 18, 18)]
    assert net.node_unknown_names()[:4] == ("2.psi", "2.theta", "2.phi", "2.delta1")
    for n_ends, groups in ((2, (0, 1)), (3, (0, 1, 2)), (4, (0, 0, 1, 1)), (5, (0, 1, 1, 2, 0))):
        for kind in (Pin(groups=groups), Flexible(groups=groups, laws=(AngleLaw("linear", k=1.0),) * (max(groups)))):
            assert kind.n_unknowns(n_ends) == kind.n_conditions(n_ends) == 7 * n_ends + max(groups) + 3


def test_json_round_trip_of_new_kinds():
    law = AngleLaw("cubic", k="k", k3=2.0, rest=0.1)
    nodes = (
        Node("A", Clamped(position=(0.0, 1.0, 0.0), motion=(0.0, {"coef": -0.5, "param": "shrink"}, 0.0)),
             (Attach("1", 0, 0.2), Attach("2", 0, -0.2))),
        Node("B", Flexible(groups=(0, 1), laws=(law,), force=(0.0, 0.0, "f")), (Attach("1", 1), Attach("2", 1, 0.4))),
    )
    net = Network(nodes, (Strip("1", MAT), Strip("2", MAT, 1.5)))
    text = json.dumps(net.to_json())
    back = Network.from_json(json.loads(text))
    assert back.to_json() == net.to_json()
    assert back.nodes[1].kind == net.nodes[1].kind and back.nodes[0].kind == net.nodes[0].kind
    arm = hinged_arm_network(3, MAT)
    assert Network.from_json(json.loads(json.dumps(arm.to_json()))).to_json() == arm.to_json()
    p = {"shrink": jnp.float64(0.3)}
    np.testing.assert_allclose(np.asarray(nodes[0].kind.location(p)), [0.0, 0.85, 0.0], atol=0)


def test_bad_joints_have_clear_errors():
    with pytest.raises(NetworkError, match="lists groups for 3 ends but 2 strip ends"):
        Node("B", Pin(groups=(0, 1, 1)), (Attach("1", 1), Attach("2", 1)))
    with pytest.raises(NetworkError, match="one group"):
        Pin(groups=(0, 0))
    with pytest.raises(NetworkError, match="0, 1, ..., G-1"):
        Pin(groups=(0, 2))
    with pytest.raises(NetworkError, match="needs 1 angle law"):
        Flexible(groups=(0, 1))
    with pytest.raises(NetworkError, match="unknown angle law 'spring'; registered laws: cubic, linear"):
        AngleLaw("spring", k=1.0)
    with pytest.raises(NetworkError, match="coefficients"):
        AngleLaw("linear", stiffness=1.0)
    with pytest.raises(NetworkError, match="does not take"):
        Network.from_json({"nodes": [{"name": "B", "kind": {"kind": "pin", "groups": [0, 1], "laws": []},
                                      "ends": []}], "strips": [{"name": "1", "material": MAT.to_json()}]})


# ----------------------------------------------------------------------------- beam model
def test_beam_model_exact_sequence():
    """The backward recurrence (exact fractions) and the tridiagonal solve agree; the ratios
    tend to 2 - sqrt(3), the last two are 2/7 and 1/2."""
    assert angle_ratios(1) == [Fraction(1, 2)] and end_stiffness(1) == Fraction(3, 2)
    assert angle_ratios(4) == [Fraction(26, 97), Fraction(7, 26), Fraction(2, 7), Fraction(1, 2)]
    for n in range(1, 12):
        g = angle_sequence(n, 0.3)
        assert g[0] == pytest.approx(0.3, abs=1e-15)
        np.testing.assert_allclose(g[1:] / g[:-1], [float(r) for r in angle_ratios(n)], rtol=1e-13)
    r = angle_ratios(12)
    assert r[-2:] == [Fraction(2, 7), Fraction(1, 2)]
    # r_i - (2 - sqrt 3) shrinks by (2 - sqrt 3)^2 per cell away from the free end
    errs = [abs(float(x) - ASYMPTOTIC_RATIO) for x in r[:-1]]
    assert errs[0] < 1e-11 and all(a < b for a, b in zip(errs[:-1], errs[1:]))
    with pytest.raises(ValueError, match="positive integer"):
        angle_ratios(0)


# ----------------------------------------------------------------------------- hinged arm
@pytest.fixture(scope="module")
def arm1():
    return hinged_arm(n=1, w_over_t=1.2)


@pytest.fixture(scope="module")
def arm2():
    return hinged_arm(n=2, w_over_t=1.2)


def _ratios(scene, n, u, g1):
    p = scene.params(gamma_1=g1)
    gam = np.array([g1] + [float(scene.problem.measures[f"gamma_{i}"](u, p)) for i in range(2, n + 2)])
    return gam[1:] / gam[:-1], float(scene.problem.measures["y_max"](u, p))


def test_hinged_arm_tends_to_linear_model_as_gamma_squared(arm2):
    """N_b = 2: the ratios r_2, r_3 tend to 2/7 and 1/2 with an error O(gamma_1^2): halving
    gamma_1 divides it by 4 (observed order 2 +- 0.1); the arm stays exactly planar."""
    lin = np.array([2 / 7, 1 / 2])
    errs = []
    for gdeg in (4.0, 8.0, 16.0):
        g = math.radians(gdeg)
        res = C.newton(arm2.problem, arm2.start(g), {"gamma_1": g}, tol=1e-12)
        assert bool(res.converged) and int(res.iterations) <= 6
        r, y_max = _ratios(arm2, 2, res.u, g)
        assert y_max == 0.0
        errs.append(np.abs(r - lin).max())
    orders = np.log2(np.array(errs[1:]) / np.array(errs[:-1]))
    assert errs[0] < 1e-4
    np.testing.assert_allclose(orders, 2.0, atol=0.1)


# ----------------------------------------------------------------------------- flexible joint
def _flexible_bigon():
    """The bigon with its free node a flexible joint of stiffness ``k`` (a parameter): the
    rest angle is the rigid bigon's, so ``k -> inf`` is the rigid node and ``k = 0`` the pin
    (the 1-cell hinged arm)."""
    strips = (Strip("b1", MAT), Strip("r1", MAT))
    nodes = (
        Node("1", Clamped(), (Attach("b1", 0, {"coef": 0.5, "param": "gamma_1"}),
                              Attach("r1", 0, {"coef": -0.5, "param": "gamma_1"}))),
        Node("2", Flexible(groups=(0, 1), laws=(AngleLaw("linear", k="k"),)),
             (Attach("b1", 1), Attach("r1", 1, "gamma_1"))),
    )
    sh = Shooting(Network(nodes, strips), 2, Integrator("dopri8", 8))
    prob = Problem(sh.residual, sh.n_unknowns, {"gamma_1": 0.5, "w_over_t": 1.2, "k": 1.0},
                   jacobian=sh.jacobian, description={"scene": "test-flexible-bigon"})
    return sh, prob


def test_flexible_joint_limits(arm1):
    """Stiff spring -> the rigid bigon (exact two-arc solution), error ~ 1/k; soft spring ->
    the pin (the 1-cell hinged arm solved independently), error ~ k."""
    g = math.radians(30.0)
    sh, prob = _flexible_bigon()
    rigid_Y = planar_bigon_states(g, jnp.arange(2) / 2.0)
    rigid_u = sh.pack(rigid_Y, jnp.zeros(2), jnp.array([0.0, 0.0, 0.5 * g, 0.0]))
    pin = C.newton(arm1.problem, arm1.start(g), {"gamma_1": g}, tol=1e-12)
    assert bool(pin.converged)
    # same layout (strips b1, r1; node unknowns psi, theta, phi, delta1), but the arm's red
    # end is attached at 0 and the flexible bigon's at gamma_1: delta differs by gamma_1
    pin_u = pin.u.at[-1].add(-g)
    u = rigid_u
    stiff, soft = {}, {}
    for log_k in np.arange(7.0, -7.5, -0.5):  # a homotopy in the stiffness: each solve starts at the last
        res = C.newton(prob, u, {"gamma_1": g, "k": 10.0**log_k}, tol=1e-12)
        assert bool(res.converged), log_k
        u = res.u
        if log_k in (6.0, 5.0):
            stiff[log_k] = float(jnp.max(jnp.abs(u - rigid_u)))
        if log_k in (-5.0, -6.0):
            soft[log_k] = float(jnp.max(jnp.abs(u - pin_u)))
    assert stiff[6.0] < 1e-4 and soft[-6.0] < 1e-4
    assert stiff[5.0] / stiff[6.0] == pytest.approx(10.0, rel=0.02)
    assert soft[-5.0] / soft[-6.0] == pytest.approx(10.0, rel=0.02)
    # the pin really differs from the rigid node (the test is not vacuous)
    assert float(jnp.max(jnp.abs(pin_u - rigid_u))) > 0.1


def test_registered_law_is_used():
    """A user law registered by name is evaluated in the residual and described in JSON."""

    @register_angle_law("test_quadratic_softening", ("k", "c"))
    def _law(delta, k, c):
        return k * delta - c * delta**2

    law = AngleLaw("test_quadratic_softening", k=2.0, c=3.0)
    assert float(law(jnp.float64(0.5), {})) == pytest.approx(2.0 * 0.5 - 3.0 * 0.25, abs=1e-15)
    assert AngleLaw.from_json(json.loads(json.dumps(law.to_json()))) == law


# ----------------------------------------------------------------------------- networks from data
def test_network_file_errors_name_the_fault(tmp_path, capsys):
    """Foreign or ill-posed network files end with one line naming the entry (CLI exit 2)."""
    from rodnet.cli import main
    from rodnet.scenes.from_file import check_description, read_network_file
    from rodnet.scenes.gridshell import gridshell_description

    desc = gridshell_description()
    net = check_description(desc)
    assert [c["unknowns"] for c in net.counts()] == [7] * 8 + [32] * 4
    assert all(c["unknowns"] == c["conditions"] for c in net.counts())

    def refused(obj, match, suffix=".json"):
        path = tmp_path / f"net{suffix}"
        path.write_text(obj if isinstance(obj, str) else json.dumps(obj))
        with pytest.raises(NetworkError, match=match):
            read_network_file(str(path))
        code = main(["trace", "network", "--file", str(path), "--param", "shrink", "--from", "0.05", "--to", "0.1",
                     "--out", str(tmp_path / "out.h5")])
        err = capsys.readouterr().err
        assert code == 2 and err.count("\n") == 1 and "error:" in err, err
        assert not (tmp_path / "out.h5").exists()

    refused("{not json", "not valid JSON")
    refused("nodes = 3\n[", "not valid TOML", suffix=".toml")
    refused({**desc, "colour": "red"}, r"unknown entries \['colour'\]")
    refused({**desc, "params": {"w_over_t": 5.0}}, r"reads parameters \['shrink'\]")
    no_guess = json.loads(json.dumps(desc))
    del no_guess["nodes"][-1]["guess"]
    refused(no_guess, "node 'c11' \\(pin\\) needs a 'guess'")
    ill = json.loads(json.dumps(desc))
    del ill["nodes"][-1]["ends"][-1]
    refused(ill, "node 'c11': its pin joint lists groups for 4 ends but 3 strip ends are attached")
    ill["nodes"][-1]["kind"]["groups"] = [0, 0, 1]
    refused(ill, "strip 'y1_2' has no '0' end")
    bad_law = json.loads(json.dumps(desc))
    bad_law["nodes"][-1]["kind"] = {"kind": "flexible", "groups": [0, 0, 1, 1], "laws": [{"law": "spring"}]}
    refused(bad_law, "unknown angle law 'spring'")
    with pytest.raises(FileNotFoundError, match="does not exist"):
        read_network_file(str(tmp_path / "missing.json"))


def test_cli_scene_options_refused(tmp_path, capsys):
    from rodnet.cli import main

    out = str(tmp_path / "x.h5")
    for argv, needle in (
        (["trace", "network", "--param", "shrink", "--from", "0", "--to", "1", "--out", out], "needs --file"),
        (["trace", "bigon", "--file", "net.json", "--from", "1", "--to", "2", "--out", out], "--file is an option of the network"),
        (["trace", "hinged-arm", "--cells", "IIO", "--param", "gamma_1", "--from", "5", "--to", "6", "--out", out],
         "options of the ring scene"),
        (["trace", "hinged-arm", "--n", "2", "--param", "gamma", "--from", "5", "--to", "6", "--out", out],
         "--param 'gamma' is not a parameter of hinged-arm; it has: gamma_1, w_over_t"),
    ):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert needle in err and err.count("\n") == 1, err
    assert not (tmp_path / "x.h5").exists()


def test_toml_description_equals_json(tmp_path):
    """A TOML file (Python's tomllib) describes the same network as the JSON one."""
    from rodnet.scenes.from_file import read_network_file

    toml = '''
name = "cantilever"
params = { f = 0.1 }
[[strips]]
name = "1"
length = 2.0
material = { kind = "rigidities", a = 1.5, b = 3.0 }
[[nodes]]
name = "A"
kind = { kind = "clamped" }
ends = [ { strip = "1", end = 0 } ]
[[nodes]]
name = "B"
kind = { kind = "free_rigid", force = [0.0, 0.0, { coef = -1.0, param = "f" }] }
ends = [ { strip = "1", end = 1 } ]
guess = { position = [2.0, 0.0, 0.0] }
'''
    (tmp_path / "c.toml").write_text(toml)
    obj = read_network_file(str(tmp_path / "c.toml"))
    (tmp_path / "c.json").write_text(json.dumps(obj))
    assert Network.from_json(read_network_file(str(tmp_path / "c.json"))).to_json() == Network.from_json(obj).to_json()


# ----------------------------------------------------------------------------- slow reproductions
@pytest.mark.slow
@pytest.mark.parametrize("n", [5])
def test_hinged_arm_table(n):
    """Figure HingedBigonArmConfigSet (N_b = 5; notebooks/05_networks.ipynb and
    benchmarks/networks.py do N_b = 1..5): traced from 5 to 135 deg, planar throughout, no
    branch point; at 45, 90, 135 deg the ratios stay within 0.03 of the linear model's."""
    from rodnet.studies.hinged_arm import arm_angles

    out = arm_angles(hinged_arm(n=n, w_over_t=1.2))
    br = out["branch"]
    assert br.status == "complete" and not br.specials("bp")
    assert float(np.max(np.abs(br.measures["y_max"]))) < 1e-12
    for row in out["rows"]:
        assert row["residual"] < 1e-10 and row["y_max"] < 1e-12
        np.testing.assert_allclose(row["ratios"], row["linear"], atol=0.03)


@pytest.mark.slow
def test_hinged_arm_cli(tmp_path, capsys):
    """``rodnet trace hinged-arm`` stores gamma_2.. as angle measures (degrees in info)."""
    from rodnet.cli import main

    out = tmp_path / "arm.h5"
    assert main(["trace", "hinged-arm", "--n", "2", "--w-over-t", "1.2", "--param", "gamma_1", "--from", "5",
                 "--to", "45", "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["info", str(out), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    end = [sp for sp in info["branches"][0]["special"] if sp["kind"] == "end"][-1]
    assert end["params"]["gamma_1"] == pytest.approx(45.0, abs=1e-9)
    g2, g3 = end["measures"]["gamma_2"], end["measures"]["gamma_3"]
    assert 0.25 < g2 / 45.0 < 0.32 and 0.45 < g3 / g2 < 0.55


@pytest.mark.slow
def test_gridshell_from_data(tmp_path):
    """The 2x2 gridshell built only from examples/gridshell_2x2.json: the start (Newton
    homotopy) is a 4-fold symmetric dome; traced in the boundary shrink it rises
    monotonically at first, the branch is stored and renders."""
    import pathlib

    import matplotlib

    matplotlib.use("Agg")
    from rodnet.scenes import build_scene
    from rodnet.render import render_shape
    from rodnet.scenes.from_file import read_network_file

    path = pathlib.Path(__file__).resolve().parents[1] / "examples" / "gridshell_2x2.json"
    scene = build_scene("network", description=read_network_file(str(path)))
    u0 = scene.start(0.05)
    d = scene.describe(u0, scene.params())
    assert d["residual_max"] < 1e-10 and d["z_max"] > 0.1 and abs(d["z_min"]) < 1e-12
    deltas = [d[f"c{i}{j}_delta1"] for i in range(2) for j in range(2)]
    np.testing.assert_allclose(np.abs(deltas), abs(deltas[0]), rtol=1e-9)  # the dome's symmetry
    br = C.trace(scene.problem, np.asarray(u0), "shrink", params=scene.params(), bounds=(0.01, 0.3),
                 path=str(tmp_path / "grid.h5"), name="dome", max_points=60, ds=0.05, ds_max=0.2, tol=1e-11)
    assert br.status == "complete"
    back = C.load(str(tmp_path / "grid.h5"), "dome")
    assert len(back) == len(br) and back.description["scene"] == "network"
    z = back.measures["z_max"]
    assert z[-1] > z[0]
    render_shape(scene, br.u[-1], br.point(len(br) - 1).params)
