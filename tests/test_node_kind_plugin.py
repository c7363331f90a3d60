r"""A node kind defined outside rodnet, in one class: registered, round-tripped through JSON and
traced by the command line (``rodnet trace network``), which loads it through the network
file's ``"plugins"`` entry.

The kind, :class:`TorsionSpring`, joins two strip ends by a hinge about their shared normal
``d2`` held by a linear torsional spring. The check is a cantilever of two unit strips
``A`` (clamped at the origin) and ``B`` joined by the spring at ``J`` and loaded at its free
tip ``T`` by a moment ``m`` about ``d2``. Without forces the moment is ``m d2`` everywhere, so
(exactly, for every ``m``) each strip bends into a circular arc of curvature ``k2 = m / b``
in the ``x``-``z`` plane, the spring turns by ``delta = m / k`` and the elastic energy of
the strips is ``m^2 (l_A + l_B) / (2 b)``; the tip lies where the two arcs and the kink put
it. The continuation computes ``delta`` (the kind's own unknown), the node heights and the
energy; they are compared with these closed forms.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys
from typing import ClassVar

import jax.numpy as jnp
import numpy as np
import pytest

from continuation.store import load
from rodnet.network import EndData, Network, NetworkError, NodeKind, register_node_kind
from rodnet.network.kind import node_kinds
from rodnet.params import Expr, as_expr
from rodnet.rotations import directors, euler312_to_quat, quat_to_euler312, rotate_about_d2
from rodnet.scenes.from_file import check_description


@register_node_kind
@dataclasses.dataclass(frozen=True)
class TorsionSpring(NodeKind):
    r"""Two strip ends joined by a hinge about their shared normal ``d2`` with a linear
    torsional spring: the moment ``tau = stiffness (delta - rest)`` about ``d2``.

    Own unknowns: the 3-1-2 Euler angles ``(psi, theta, phi)`` of the node frame ``q_node``
    (the frame of side 0) and the hinge angle ``delta1`` (rad): end 0 has the frame
    ``q_node (x) about_d2(beta_0)``, end 1 ``q_node (x) about_d2(beta_1 + delta)``, so both
    sides keep the normal ``d2`` of ``q_node``. The spring exerts ``+tau d2`` on side 0 and
    ``-tau d2`` on side 1 (its energy ``tau^2 / (2 k)`` grows with ``|delta - rest|``).

    Conditions (``7 n + 4 = 18`` for the ``n = 2`` ends, equal to the ``14 + 4`` unknowns),
    with ``m_j = sigma_j M_j`` the moment strip end ``j`` exerts on the node and
    ``d1, d2, d3`` the directors of ``q_node``:

    * force balance ``sigma_0 N_0 + sigma_1 N_1 = 0`` (3);
    * moment balance across the hinge axis, ``(m_0 + m_1) . d1 = 0`` and ``. d3 = 0`` (2);
    * moment balance of each side about the hinge axis: ``m_0 . d2 + tau = 0`` and
      ``m_1 . d2 - tau = 0`` (2; their sum is the ``d2`` part of the full balance);
    * position continuity ``X_1 - X_0 = 0`` (3);
    * orientations ``q_0 - q_node (x) about_d2(beta_0)``, ``q_1 - q_node (x) about_d2(beta_1 + delta)`` (8).

    ``stiffness = 0`` is a frictionless pin, ``stiffness -> infinity`` forces ``delta = rest``
    (the rigid node). The kind has no rule for the stability test.
    """

    kind: ClassVar[str] = "torsion_spring"
    stiffness: Expr = Expr()
    rest: Expr = Expr()

    def __post_init__(self):
        object.__setattr__(self, "stiffness", as_expr(self.stiffness))
        object.__setattr__(self, "rest", as_expr(self.rest))

    @property
    def unknown_names(self) -> tuple[str, ...]:
        return ("psi", "theta", "phi", "delta1")

    @property
    def unknown_units(self) -> dict[str, str]:
        return {u: "rad" for u in self.unknown_names}

    def check_ends(self, n_ends: int) -> str | None:
        return None if n_ends == 2 else f"a torsion spring joins 2 strip ends, not {n_ends}"

    def n_conditions(self, n_ends: int) -> int:
        return 7 * n_ends + 4

    def residual(self, ends: EndData, own, p):
        q_node = euler312_to_quat(own[0], own[1], own[2])
        delta = own[3]
        turn = jnp.stack([jnp.zeros(()), delta])
        target = rotate_about_d2(jnp.broadcast_to(q_node, ends.q.shape), ends.angle + turn)
        d = directors(q_node)  # columns d1, d2, d3
        on_node = ends.sign[:, None] * ends.moment  # (2, 3)
        total = jnp.sum(on_node, axis=0)
        tau = self.stiffness(p) * (delta - self.rest(p))
        return jnp.concatenate([
            jnp.sum(ends.sign[:, None] * ends.force, axis=0),
            jnp.stack([total @ d[:, 0], total @ d[:, 2]]),
            jnp.stack([on_node[0] @ d[:, 1] + tau, on_node[1] @ d[:, 1] - tau]),
            ends.x[1] - ends.x[0],
            (ends.q - target).reshape(-1),
        ])

    def start_unknowns(self, frame, deltas):
        angles = [float(v) for v in quat_to_euler312(jnp.asarray(frame, dtype=jnp.float64))]
        delta = float(deltas[0]) if len(deltas) else 0.0
        return angles + [delta], [0.0, delta]

    def to_json(self) -> dict:
        return {"kind": self.kind, "stiffness": self.stiffness.to_json(), "rest": self.rest.to_json()}


A_RIGIDITY, B_RIGIDITY, K_SPRING = 3.0, 1.3, 4.0
M_END = 0.8


def cantilever(plugins) -> dict:
    """The network file of the module docstring's cantilever (tip moment ``m`` about ``d2 = -y``)."""
    material = {"kind": "rigidities", "a": A_RIGIDITY, "b": B_RIGIDITY}
    return {
        "name": "torsion-spring-cantilever",
        "plugins": plugins,
        "params": {"m": 0.0, "k": K_SPRING},
        "strips": [{"name": "A", "material": material, "length": 1.0},
                   {"name": "B", "material": material, "length": 1.0}],
        "nodes": [
            {"name": "O", "kind": {"kind": "clamped"}, "ends": [{"strip": "A", "end": 0}]},
            {"name": "J", "kind": {"kind": "torsion_spring", "stiffness": "k"},
             "ends": [{"strip": "A", "end": 1}, {"strip": "B", "end": 0}], "guess": {"position": [1.0, 0.0, 0.0]}},
            {"name": "T", "kind": {"kind": "free_rigid", "moment": [0.0, {"coef": -1.0, "param": "m"}, 0.0]},
             "ends": [{"strip": "B", "end": 1}], "guess": {"position": [2.0, 0.0, 0.0]}},
        ],
    }


def arc_heights(m: float) -> tuple[float, float]:
    """Heights of the joint and of the tip: arcs of curvature ``m / b``, a kink ``m / k``."""
    kappa = m / B_RIGIDITY
    if kappa == 0.0:
        return 0.0, 0.0
    z_joint = (1.0 - math.cos(kappa)) / kappa
    start = kappa + m / K_SPRING  # the tangent's angle from x towards z leaving the joint
    return z_joint, z_joint + (math.cos(start) - math.cos(start + kappa)) / kappa


def test_the_kind_round_trips_through_json():
    assert node_kinds()["torsion_spring"] is TorsionSpring
    net = check_description(cantilever([os.path.abspath(__file__)]))  # the file is this module: not re-imported
    assert node_kinds()["torsion_spring"] is TorsionSpring
    assert isinstance(net.nodes[1].kind, TorsionSpring) and net.nodes[1].kind.stiffness == Expr(coef=1.0, param="k")
    text = json.dumps(net.to_json())
    back = Network.from_json(json.loads(text))
    assert back.nodes[1].kind == net.nodes[1].kind and json.dumps(back.to_json()) == text
    assert [c["unknowns"] for c in back.counts()] == [7, 18, 10]
    assert all(c["unknowns"] == c["conditions"] for c in back.counts())
    with pytest.raises(NetworkError, match=r"torsion_spring node does not take \['axis'\]"):
        Network.from_json({**net.to_json(), "nodes": [net.nodes[0].to_json(),
                                                      {**net.nodes[1].to_json(), "kind": {"kind": "torsion_spring", "axis": 1}},
                                                      net.nodes[2].to_json()]})
    with pytest.raises(NetworkError, match="plugin module 'no_such_rodnet_plugin' is not on the import path"):
        check_description(cantilever(["no_such_rodnet_plugin"]))


@pytest.mark.slow  # compiling the continuation kernels of a new network takes a minute on a loaded machine
def test_rodnet_trace_network_loads_the_plugin_and_matches_the_closed_form(tmp_path):
    """The CLI in a fresh process finds the kind only through ``plugins`` (a path relative to
    the network file), traces the tip moment, and the branch matches the closed form."""
    here = os.path.dirname(os.path.abspath(__file__))
    path = tmp_path / "cantilever.json"
    path.write_text(json.dumps(cantilever([os.path.relpath(os.path.abspath(__file__), tmp_path)])))
    out = tmp_path / "c.h5"
    proc = subprocess.run([sys.executable, "-m", "rodnet.cli", "trace", "network", "--file", str(path),
                           "--param", "m", "--from", "0", "--to", str(M_END), "--out", str(out)],
                          capture_output=True, text=True, timeout=600, cwd=here)
    assert proc.returncode == 0, proc.stderr
    branch = load(str(out), "main")
    assert branch.status == "complete", branch.status
    m = branch.params["m"]
    assert len(branch) >= 3 and m[0] == pytest.approx(0.0, abs=1e-12) and m[-1] == pytest.approx(M_END, abs=1e-9)
    # the spring: delta = m / k (moment balance of side 1), to the Newton tolerance
    np.testing.assert_allclose(branch.measures["J_delta1"], m / K_SPRING, rtol=0, atol=1e-9)
    # the strips: energy m^2 (l_A + l_B) / (2 b); the tip where two arcs and the kink put it
    np.testing.assert_allclose(branch.measures["epsilon"], m**2 / B_RIGIDITY, rtol=0, atol=1e-9)
    tip = np.array([arc_heights(float(v))[1] for v in m])
    np.testing.assert_allclose(branch.measures["z_max"], tip, rtol=0, atol=1e-8)
    assert tip[-1] > 0.5  # far from the straight line: the kink and the arcs are tested


def test_a_bad_plugin_entry_is_one_line_and_a_broken_plugin_is_the_bug_it_is(tmp_path, capsys):
    """An entry that names no file is an error of input (one line, exit status 2); an exception
    raised by the plugin's own code is a bug, which the command line does not catch (so Python
    shows its traceback)."""
    from rodnet.cli import main

    (tmp_path / "broken_kind.py").write_text('raise RuntimeError("a bug in the plugin")\n')

    def trace(plugins):
        path = tmp_path / "net.json"
        path.write_text(json.dumps(cantilever(plugins)))
        return main(["trace", "network", "--file", str(path), "--param", "m", "--from", "0", "--to", "0.1",
                     "--out", str(tmp_path / "x.h5")])

    assert trace(["missing_kind.py"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "plugin file" in lines[0] and "missing_kind.py does not exist" in lines[0], lines
    with pytest.raises(RuntimeError, match="a bug in the plugin"):
        trace(["broken_kind.py"])
    assert not any("broken_kind" in name for name in sys.modules)
    assert not (tmp_path / "x.h5").exists()
