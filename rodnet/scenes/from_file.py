r"""A network scene built only from a data description (a dict, a JSON or a TOML file).

Description (the network part is exactly :meth:`rodnet.network.Network.to_json`)::

    {
      "name": "gridshell-2x2",                     # optional, for messages and plots
      "params": {"shrink": 0.05, "w_over_t": 5.0},  # every parameter the network reads, with defaults
      "units": {"tilt": "rad"},                     # optional: angle-valued parameters (degrees at the CLI)
      "strips": [{"name": "x1a", "material": {"kind": "aspect_ratio", "w_over_t": "w_over_t"},
                  "length": 1.0, "natural": [0, 0, 0]}, ...],
      "nodes": [{"name": "c11", "kind": {"kind": "pin", "groups": [0, 0, 1, 1]},
                 "ends": [{"strip": "x1a", "end": 1, "angle": 0.0}, ...],
                 "guess": {"position": [x, y, z], "frame": [q1, q2, q3, q4], "deltas": [0.0]}}, ...],
      "gravity": 0.0,                                # optional
      "plugins": ["my_kinds", "kinds/torsion.py"]    # optional: modules that define node kinds
    }

Node kinds defined outside rodnet (a :class:`rodnet.network.NodeKind` subclass registered
with :func:`rodnet.network.register_node_kind`) are found through ``plugins``: each entry
is a Python module, imported before the network is decoded so that its kinds register.
An entry ending in ``.py`` is a file, relative to the network file's directory (made
absolute by :func:`read_network_file`, so a stored description still finds it); any other
entry is a module name on the import path (``importlib.import_module``). A file already
imported under some name (a module of the running program) is not imported again.

Each node that is not clamped needs a ``guess``: a ``position`` and optionally a node
``frame`` (unit quaternion, default identity) or ``euler`` (3-1-2 angles, rad) and the
joint angles ``deltas`` of a pin/flexible node (default 0); the kind turns the guess into
its own unknowns (:meth:`rodnet.network.NodeKind.start_unknowns`). A clamp's own position,
motion and frame are used.

Start (:func:`guess_from_nodes`): what can be said about a general network is its node
geometry, so the start is built from it. Each strip runs from the position of its ``0``
node to that of its ``1`` node as the cubic Hermite curve with the end tangents of the
strip's frames there (``d3`` of ``q_node (x) about_d2(beta + delta)``, scaled by the
strip length); its frame turns at a constant body rate from one end frame to the other
(``q(s) = q_0 (x) exp(s v)``, ``v = log(q_0^* q_1)``, which fixes ``k1, k2, tau``), with
``N = 0`` and ``mu = 0``. This is a guess, not a solution: Newton corrects it, and it
converges when the node guesses are close to an equilibrium (straight strips between
node positions of a flat network; the small-amplitude buckled mode of a gridshell,
:mod:`rodnet.scenes.gridshell`). Far from one it fails, and the scene says so; a
homotopy in a load or an angle parameter (a trace from a state that is known) is then
the way in.

Measures: ``epsilon`` (elastic energy), ``z_max`` and ``z_min`` (largest and smallest
height of any node: a gridshell's rise), ``mu_max`` and, per pin/flexible node, its
joint angles ``<node>_delta<g>`` (rad) -- the change of the crossing angle.
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import math
import os
import sys
import tomllib
from collections.abc import Mapping
from typing import Any

import jax.numpy as jnp
import numpy as np

import continuation as C
from continuation.problem import Problem
from rodnet.errors import MissingFileError, RodnetError
from rodnet.network import Clamped, Network, NetworkError, SlidingClamp
from rodnet.rotations import euler312_to_quat, quat_conj, quat_mul, rotate_about_d2, tangent
from rodnet.scenes.scene import Scene, takes_shooting_options
from rodnet.shooting import ShootingOptions

__all__ = ["read_network_file", "network_scene", "guess_from_nodes", "check_description", "load_plugins"]

_TOP_KEYS = {"name", "params", "units", "strips", "nodes", "gravity", "comment", "plugins"}


def read_network_file(path: str) -> dict:
    """The description in ``path`` (``.json`` or ``.toml``), checked (:func:`check_description`)."""
    if not os.path.exists(path):
        raise MissingFileError(f"network file {path} does not exist")
    ext = os.path.splitext(path)[1].lower()
    try:
        if ext == ".toml":
            with open(path, "rb") as f:
                obj = tomllib.load(f)
        elif ext == ".json":
            with open(path) as f:
                obj = json.load(f)
        else:
            raise NetworkError(f"network file {path}: unknown format {ext or '(no extension)'}; use .json or .toml")
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise NetworkError(f"network file {path} is not valid JSON: {error}") from None
    except Exception as error:  # tomllib.TOMLDecodeError
        if isinstance(error, NetworkError):
            raise
        raise NetworkError(f"network file {path} is not valid TOML: {error}") from None
    if isinstance(obj, Mapping) and isinstance(obj.get("plugins"), list):
        here = os.path.dirname(os.path.abspath(path))
        obj["plugins"] = [os.path.normpath(os.path.join(here, entry))
                          if isinstance(entry, str) and entry.endswith(".py") else entry for entry in obj["plugins"]]
    check_description(obj, where=f"network file {path}")
    return obj


def load_plugins(entries, where: str = "network description") -> None:
    """Import the modules named by a description's ``plugins`` (module docstring), so that the
    node kinds they define are registered; :class:`NetworkError` for an entry that cannot be
    found. An exception raised while a found module runs is its own (a bug of the plugin)."""
    if not isinstance(entries, list) or not all(isinstance(e, str) and e for e in entries):
        raise NetworkError(f"{where}: 'plugins' is a list of module names or .py files, got {entries!r}")
    for entry in entries:
        if not entry.endswith(".py"):
            if importlib.util.find_spec(entry) is None:
                raise NetworkError(f"{where}: plugin module {entry!r} is not on the import path")
            importlib.import_module(entry)
            continue
        path = os.path.abspath(entry)
        if not os.path.isfile(path):
            raise NetworkError(f"{where}: plugin file {entry} does not exist")
        if any(_same_file(getattr(m, "__file__", None), path) for m in list(sys.modules.values())):
            continue
        name = "rodnet_plugin_" + "".join(c if c.isalnum() else "_" for c in path)
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        try:
            spec.loader.exec_module(module)
        except BaseException:
            del sys.modules[name]  # a failed import leaves no half module behind
            raise


def _same_file(a, b) -> bool:
    try:
        return a is not None and os.path.samefile(a, b)
    except OSError:
        return False


def check_description(obj: Any, where: str = "network description") -> Network:
    """Validate a description; returns its :class:`Network`. Raises :class:`NetworkError`
    naming the entry at fault and what would be valid."""
    if not isinstance(obj, Mapping):
        raise NetworkError(f"{where}: expected an object with 'params', 'strips' and 'nodes', got {type(obj).__name__}")
    extra = sorted(set(obj) - _TOP_KEYS)
    if extra:
        raise NetworkError(f"{where}: unknown entries {extra}; valid: {sorted(_TOP_KEYS)}")
    for key in ("strips", "nodes"):
        if not isinstance(obj.get(key), list) or not obj[key]:
            raise NetworkError(f"{where}: '{key}' must be a non-empty list")
    params = obj.get("params", {})
    if not isinstance(params, Mapping) or not all(isinstance(v, (int, float)) and math.isfinite(v)
                                                  for v in params.values()):
        raise NetworkError(f"{where}: 'params' maps parameter names to finite numbers, got {params!r}")
    for node in obj["nodes"]:
        if not isinstance(node, Mapping) or "name" not in node:
            raise NetworkError(f"{where}: every node is an object with a 'name', got {node!r}")
        if "guess" in node:
            _node_guess(node, where)
    if "plugins" in obj:
        load_plugins(obj["plugins"], where)
    try:
        net = Network.from_json({k: obj[k] for k in ("nodes", "strips", "gravity") if k in obj})
    except RodnetError as error:  # the network's own, or a material or parameter expression refused
        raise NetworkError(f"{where}: {error}") from None
    units = obj.get("units", {})
    if not isinstance(units, Mapping) or not all(k in params and v in ("rad", "") for k, v in units.items()):
        raise NetworkError(f"{where}: 'units' maps parameters of 'params' to \"rad\" or \"\", got {units!r}")
    used = _used_params(obj)
    missing = sorted(used - set(params))
    if missing:
        raise NetworkError(f"{where}: the network reads parameters {missing} that 'params' does not give defaults for")
    try:
        net.check_params(params)
    except NetworkError as error:
        raise NetworkError(f"{where}: {error}") from None
    for node in net.nodes:
        raw = next(n for n in obj["nodes"] if n["name"] == node.name)
        if not isinstance(node.kind, (Clamped, SlidingClamp)) and "guess" not in raw:
            raise NetworkError(f"{where}: node {node.name!r} ({node.kind.kind}) needs a 'guess' with its 'position' "
                               "(and optionally 'frame' or 'euler', and 'deltas' of a joint) to build a start")
    return net


def _used_params(obj) -> set[str]:
    """Parameter names that any ``Expr`` of the description reads."""
    found: set[str] = set()

    def walk(v, key=None):
        if isinstance(v, Mapping):
            if set(v) <= {"offset", "coef", "param"} and "param" in v:
                if v["param"] is not None:
                    found.add(v["param"])
                return
            for k, x in v.items():
                if k in ("name", "strip", "law", "guess") or (k == "kind" and isinstance(x, str)):
                    continue
                walk(x, k)
        elif isinstance(v, list):
            for x in v:
                walk(x, key)
        elif isinstance(v, str) and key not in ("name", "strip", "kind", "law"):
            found.add(v)

    walk({k: obj[k] for k in ("nodes", "strips", "gravity") if k in obj})
    return found


def _node_guess(node: Mapping, where: str) -> dict:
    g = node["guess"]
    name = node["name"]
    if not isinstance(g, Mapping) or "position" not in g:
        raise NetworkError(f"{where}: node {name!r}: 'guess' needs a 'position' [x, y, z]")
    extra = sorted(set(g) - {"position", "frame", "euler", "deltas"})
    if extra:
        raise NetworkError(f"{where}: node {name!r}: unknown guess entries {extra}; valid: position, frame, euler, deltas")
    pos = np.asarray(g["position"], dtype=np.float64)
    if pos.shape != (3,) or not np.all(np.isfinite(pos)):
        raise NetworkError(f"{where}: node {name!r}: guess position must be 3 finite numbers, got {g['position']!r}")
    if "frame" in g and "euler" in g:
        raise NetworkError(f"{where}: node {name!r}: give the guess frame as 'frame' or 'euler', not both")
    if "frame" in g:
        q = np.asarray(g["frame"], dtype=np.float64)
        if q.shape != (4,) or not np.all(np.isfinite(q)) or abs(np.linalg.norm(q) - 1) > 1e-9:
            raise NetworkError(f"{where}: node {name!r}: guess frame must be a unit quaternion, got {g['frame']!r}")
    else:
        e = np.asarray(g.get("euler", (0.0, 0.0, 0.0)), dtype=np.float64)
        if e.shape != (3,) or not np.all(np.isfinite(e)):
            raise NetworkError(f"{where}: node {name!r}: guess euler must be 3 finite angles (rad), got {g['euler']!r}")
        q = np.asarray(euler312_to_quat(*e))
    deltas = np.asarray(g.get("deltas", ()), dtype=np.float64).reshape(-1)
    return {"position": pos, "frame": q, "deltas": deltas}


def _slerp_states(q0, q1, x0, x1, length, s):
    """Guess states ``(n_s, 13)`` of one strip between two end frames and positions."""
    q0 = np.asarray(q0, dtype=np.float64)
    q1 = np.asarray(q1, dtype=np.float64)
    if np.dot(q0, q1) < 0:
        q1 = -q1
    rel = np.asarray(quat_mul(quat_conj(jnp.asarray(q0)), jnp.asarray(q1)))
    half = math.atan2(np.linalg.norm(rel[1:]), rel[0])  # rel = (cos h, sin h n)
    axis = rel[1:] / np.linalg.norm(rel[1:]) if np.linalg.norm(rel[1:]) > 1e-15 else np.zeros(3)
    w = half * axis  # q(s) = q0 (x) (cos(s h), sin(s h) n) = q0 (x) exp(s (0, w))
    s = np.asarray(s, dtype=np.float64)
    qs = np.stack([np.cos(s * half), *(np.sin(s * half)[None, :] * axis[:, None])], axis=1)
    qs = np.asarray(quat_mul(jnp.broadcast_to(jnp.asarray(q0), qs.shape), jnp.asarray(qs)))
    tau, k2, k1 = 2 * w[0] / length, -2 * w[1] / length, 2 * w[2] / length  # q' = l q (x) (0, tau, -k2, k1)/2
    t0 = np.asarray(tangent(jnp.asarray(q0))) * length
    t1 = np.asarray(tangent(jnp.asarray(q1))) * length
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    X = h00[:, None] * x0 + h10[:, None] * t0 + h01[:, None] * x1 + h11[:, None] * t1
    n = s.shape[0]
    curv = np.tile([k1, k2, tau], (n, 1))
    return np.concatenate([np.zeros((n, 3)), curv, qs, X], axis=1)


def guess_from_nodes(network: Network, description: Mapping, p: Mapping[str, float], s_starts) -> tuple:
    """The start guess of the module docstring: ``(Y (K, M, 13), mu (K,), node_u)`` as NumPy."""
    raw = {n["name"]: n for n in description["nodes"]}
    frames, positions, deltas = {}, {}, {}
    for node in network.nodes:
        kind = node.kind
        if isinstance(kind, Clamped):
            frames[node.name] = np.asarray(kind.frame)
            positions[node.name] = np.asarray(kind.location(p))
        elif isinstance(kind, SlidingClamp):
            frames[node.name] = np.asarray(kind.frame)
            positions[node.name] = np.asarray(raw[node.name]["guess"]["position"], dtype=np.float64) \
                if "guess" in raw[node.name] else np.asarray(kind.position)
        else:
            g = _node_guess(raw[node.name], "network description")
            frames[node.name], positions[node.name] = g["frame"], g["position"]
            deltas[node.name] = g["deltas"]
    node_u, turns = [], {}
    for node in network.nodes:
        names = node.kind.unknown_names
        try:
            made = node.kind.start_unknowns(frames[node.name], deltas.get(node.name, np.zeros(0)))
        except NetworkError as error:
            raise NetworkError(f"node {node.name!r}: {error}") from None
        if made is None or len(made[0]) != len(names):
            raise NetworkError(f"node {node.name!r} ({node.kind.kind}): no start guess for its unknowns {names}")
        node_u += [float(v) for v in made[0]]
        turns[node.name] = made[1]
    end_frame = {}
    for node in network.nodes:
        turn = turns[node.name]
        for j, att in enumerate(node.ends):
            beta = float(att.angle.default(p))
            if turn is not None:
                beta += float(turn[j])
            q = np.asarray(rotate_about_d2(jnp.asarray(frames[node.name]), beta)) * att.qsign
            end_frame[(att.strip, att.end)] = (q, positions[node.name])
    Y = []
    for strip in network.strips:
        (q0, x0), (q1, x1) = end_frame[(strip.name, 0)], end_frame[(strip.name, 1)]
        Y.append(_slerp_states(q0, q1, x0, x1, float(strip.length.default(p)), s_starts))
    return np.stack(Y), np.zeros(network.n_strips), np.asarray(node_u, dtype=np.float64)


def homotopy_solve(problem: Problem, u0, values: Mapping[str, float], *, tol: float = 1e-11,
                   max_points: int = 400) -> np.ndarray:
    r"""Solve ``F(u, p) = 0`` from a guess ``u0`` that Newton alone does not converge from,
    by the Newton homotopy ``H(u, lam) = F(u, p) - (1 - lam) F(u0, p)``: ``u0`` solves it
    exactly at ``lam = 0``, and pseudo-arclength continuation (:func:`continuation.trace`,
    folds in ``lam`` included) follows the path to ``lam = 1``, where ``H = F``. The path may
    fail to reach ``lam = 1`` (it can turn back or run off); then :class:`NetworkError`.

    Returns ``u`` (float64 ``(n,)``) with ``max|F| <= tol``.
    """
    p0 = problem.inputs(values)
    r0 = np.asarray(problem.residual(jnp.asarray(u0), p0))
    name = "homotopy_lambda"

    def residual(u, p):
        return problem.residual(u, p) - (1.0 - p[name]) * p["homotopy_r0"]

    hom = Problem(residual=residual, n_unknowns=problem.n_unknowns, params={**values, name: 0.0},
                  jacobian=problem.jacobian, data={"homotopy_r0": r0},
                  description={"homotopy": dict(problem.description)})

    br = C.trace(hom, np.asarray(u0), name, params={**values, name: 0.0}, bounds=(-1.0, 1.0), tol=tol,
                 ds=0.05, ds_min=1e-7, ds_max=0.25, max_points=max_points, detect_bps=False, eigen_test=False)
    lam = br.params[name]
    if len(br) == 0 or abs(float(lam[-1]) - 1.0) > 1e-12:
        reached = float(lam.max()) if len(br) else 0.0
        raise NetworkError(
            f"the start guess from the node geometry does not lead to an equilibrium: the Newton homotopy "
            f"reached lambda = {reached:.3g} of 1 ({br.status}); give node guesses closer to an equilibrium"
        )
    u = np.asarray(br.u[-1])
    res = C.newton(problem, u, values, tol=tol)
    if not bool(res.converged):
        raise NetworkError(f"the Newton homotopy ended at max|F| = {float(res.residual_norm):.2e}, not below {tol}")
    return np.asarray(res.u)


@takes_shooting_options(ShootingOptions(segments=2))
def network_scene(description: Mapping, *, shooting_options: ShootingOptions) -> Scene:
    """The scene of a network description (a dict as read by :func:`read_network_file`),
    discretised by ``shooting_options`` (default 2 segments; its fields may be given as keywords).

    Its problem's parameters are the description's ``params``; ``start(value)`` is the
    node-geometry guess (:func:`guess_from_nodes`) for the continued parameter at
    ``value`` (the parameter is found as the one the clamps' motions read, else the first).
    """
    description = json.loads(json.dumps(description))  # a plain, JSON-able copy (stored with branches)
    network = check_description(description)
    params = {k: float(v) for k, v in description.get("params", {}).items()}
    shooting = shooting_options.shooting(network)
    M = shooting.M
    s_starts = np.arange(M, dtype=np.float64) / M
    motion_params = sorted({e.param for n in network.nodes if isinstance(n.kind, Clamped) and n.kind.motion
                            for e in n.kind.motion if e.param})
    start_param = motion_params[0] if motion_params else (next(iter(params)) if params else None)

    def guess(value=None, p=None):
        """The node-geometry guess (float64 ``(n,)``) with the continued parameter at ``value``."""
        values = dict(params)
        if p is not None:
            values.update({k: float(v) for k, v in p.items()})
        if value is not None and start_param is not None:
            values[start_param] = float(value)
        Y, mu, node_u = guess_from_nodes(network, description, values, s_starts)
        return shooting.pack(jnp.asarray(Y), jnp.asarray(mu), jnp.asarray(node_u)), values

    def start(value=None, p=None, *, solve: bool = True):
        """An equilibrium with the continued parameter at ``value``: the node-geometry guess,
        corrected by Newton or, where Newton alone fails, by :func:`homotopy_solve`
        (``solve=False``: the guess itself)."""
        u0, values = guess(value, p)
        if not solve:
            return u0

        res = C.newton(problem, u0, values, tol=1e-11)
        if bool(res.converged):
            return res.u
        return jnp.asarray(homotopy_solve(problem, u0, values))

    def node_heights(u, p):
        Y0, Y1 = shooting.end_states(u, p)
        return jnp.concatenate([Y0[:, 12], Y1[:, 12]])

    measures = {
        "epsilon": lambda u, p: jnp.sum(shooting.strip_energies(u, p)),
        "z_max": lambda u, p: jnp.max(node_heights(u, p)),
        "z_min": lambda u, p: jnp.min(node_heights(u, p)),
        "mu_max": lambda u, p: jnp.max(jnp.abs(shooting.unpack(u)[1])),
    }
    units = {}
    names = network.node_unknown_names()
    ny = shooting.n_states + shooting.K
    for j, qual in enumerate(names):
        node, _, unknown = qual.partition(".")
        if unknown.startswith("delta"):
            key = f"{node}_{unknown}"
            if not key.isidentifier() or key in params:
                continue
            measures[key] = (lambda idx: lambda u, p: u[idx])(ny + j)
            units[key] = "rad"
    units.update({k: str(v) for k, v in description.get("units", {}).items()})
    stored = {"scene": "network", "description": description, **shooting_options.to_json()}
    problem = shooting.problem(
        params,
        measures=measures,
        units=units,
        description=stored,
        # node kinds from plugins are code outside rodnet: such a network's kernels are not stored
        kernel_key=None if description.get("plugins") else shooting.kernel_key(stored),
    )
    return Scene("network", problem, shooting, start)
