"""An independent reference for branch points of planar states: F_u split by the plane's mirror.

At a planar state the reflection through the network's plane maps the shooting unknowns and the
residual's rows each onto themselves up to sign, so ``F_u`` is block diagonal after a permutation:
an in-plane block (unknowns even under the reflection) and an out-of-plane block (odd ones). The
split is found here from the Jacobian alone, with no knowledge of the state's layout: rows and
columns are the two sides of a bipartite graph whose edges are the entries of ``F_u`` that are not
zero (relative to its largest), and its connected components are the blocks. The out-of-plane
block is the one holding the columns of the out-of-plane position components.

A simple branch point makes one block singular: its determinant changes sign across the point and
one of its singular values dips there; a double point held by a symmetry makes two singular values
dip (in one block, or one in each). ``det F_u = +- det(in-plane) det(out-of-plane)``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

import continuation as C


@dataclasses.dataclass(frozen=True)
class PlaneBlocks:
    """Row and column indices of the in-plane and out-of-plane blocks of ``F_u``."""

    rows: dict  # {"in-plane": (k,) int, "out-of-plane": (n-k,) int}
    cols: dict

    def block(self, jac: np.ndarray, name: str) -> np.ndarray:
        return jac[np.ix_(self.rows[name], self.cols[name])]

    def off_block_size(self, jac: np.ndarray) -> float:
        """Largest entry coupling the blocks, relative to the largest entry (0 at a planar state)."""
        a, b = "in-plane", "out-of-plane"
        off = max(np.abs(jac[np.ix_(self.rows[a], self.cols[b])]).max(),
                  np.abs(jac[np.ix_(self.rows[b], self.cols[a])]).max())
        return float(off / np.abs(jac).max())


def plane_blocks(jac: np.ndarray, out_of_plane_cols, rel_zero: float = 1e-13) -> PlaneBlocks:
    """The two blocks of ``jac`` (``(n, n)`` F_u at a planar state).

    Raises AssertionError unless the graph of nonzero entries has exactly two components, each
    square, one of them holding every column in ``out_of_plane_cols``.
    """
    n = jac.shape[0]
    r, c = np.nonzero(np.abs(jac) > rel_zero * np.abs(jac).max())
    graph = coo_matrix((np.ones(r.size), (r, n + c)), shape=(2 * n, 2 * n))
    count, label = connected_components(graph, directed=False)
    assert count == 2, f"F_u splits into {count} blocks, not two"
    oop = set(int(label[n + j]) for j in out_of_plane_cols)
    assert len(oop) == 1, "the out-of-plane position columns lie in both blocks"
    k_oop = oop.pop()
    rows = {"out-of-plane": np.flatnonzero(label[:n] == k_oop), "in-plane": np.flatnonzero(label[:n] != k_oop)}
    cols = {"out-of-plane": np.flatnonzero(label[n:] == k_oop), "in-plane": np.flatnonzero(label[n:] != k_oop)}
    for name in rows:
        assert rows[name].size == cols[name].size, f"the {name} block is not square"
    return PlaneBlocks(rows, cols)


def jacobian_at(scene, branch, gamma: float):
    """``(u, F_u)`` at ``gamma`` on ``branch``: a separate Newton solve from the nearest stored point."""
    i = int(np.argmin(np.abs(branch.params["gamma"] - gamma)))
    res = C.newton(scene.problem, branch.point(i).u, {**branch.point(i).params, "gamma": gamma})
    assert bool(res.converged), f"Newton did not converge at gamma = {gamma}"
    u = np.asarray(res.u)
    return u, np.asarray(scene.jitted("jacobian")(u, scene.params(**{**branch.point(i).params, "gamma": gamma})))


@dataclasses.dataclass(frozen=True)
class BlockEvidence:
    """What the split says about a located branch point: per block, whether ``det`` changes sign
    across it and how many singular values dip there (below a tenth of the block's smallest on
    both sides)."""

    sign_change: dict  # {"in-plane": bool, "out-of-plane": bool}
    dips: dict  # {"in-plane": int, "out-of-plane": int}

    @property
    def multiplicity(self) -> int:
        return sum(self.dips.values())

    @property
    def plane(self) -> str:
        names = [k for k, v in self.dips.items() if v > 0]
        return names[0] if len(names) == 1 else ("mixed" if names else "none")

    @classmethod
    def of(cls, blocks: dict) -> "BlockEvidence":
        """From ``{name: (left, at, right)}``, each block's matrix on one side of the point, at it and
        on the other side."""
        sign_change, dips = {}, {}
        for name, (left, at, right) in blocks.items():
            sign_change[name] = bool(np.linalg.slogdet(left)[0] * np.linalg.slogdet(right)[0] < 0)
            sv = [np.linalg.svd(x, compute_uv=False) for x in (left, at, right)]
            dips[name] = int(np.sum(sv[1] < 0.1 * min(sv[0][-1], sv[2][-1])))
        return cls(sign_change, dips)

    def consistent(self) -> bool:
        """Each block's parity of dips equals its determinant's sign change."""
        return all((self.dips[k] % 2 == 1) == self.sign_change[k] for k in self.dips)


def block_evidence(scene, branch, gamma: float, offset: float, out_of_plane_cols) -> BlockEvidence:
    """The split's evidence at a branch point located at ``gamma`` from separate solves at
    ``gamma`` and ``gamma -+ offset``."""
    jacs = [jacobian_at(scene, branch, g)[1] for g in (gamma - offset, gamma, gamma + offset)]
    blocks = plane_blocks(jacs[1], out_of_plane_cols)
    for j in jacs:
        assert blocks.off_block_size(j) < 1e-12, "the state is not planar: the blocks couple"
    return BlockEvidence.of({name: tuple(blocks.block(j, name) for j in jacs) for name in ("in-plane", "out-of-plane")})


def shooting_position_cols(scene, axis: int) -> list[int]:
    """Columns of ``u`` holding the position component ``axis`` (0 x, 1 y, 2 z) of every segment start."""
    labels = scene.shooting.unknown_labels()
    name = " " + "xyz"[axis]
    return [j for j, s in enumerate(labels) if s.startswith("strip ") and s.endswith(name)]



# -- the ring: a mirror that swaps strips (rodnet.scenes.ring_symmetry), blocks by its parity -------

@dataclasses.dataclass(frozen=True)
class MirrorBlocks:
    """``F_u`` on the even and odd subspaces of a mirror ``M`` (columns ``Q+-``, orthonormal).

    At a symmetric solution ``F_u M = T F_u`` for a row map ``T`` that may change with the state,
    so the image ``F_u Q+-`` of each subspace is its own invariant subspace ``W+-`` at every point.
    A block is ``W^T F_u Q`` with ``W`` an orthonormal basis of that image, oriented like the
    reference point's (``sign det(W_ref^T W) > 0``), so that its determinant's sign is comparable
    from point to point; its singular values are those of ``F_u Q``.
    """

    Q: dict
    W: dict  # at the reference point

    @classmethod
    def at(cls, mirror_matrix: np.ndarray, jac_ref: np.ndarray) -> "MirrorBlocks":
        vals, vecs = np.linalg.eigh(0.5 * (mirror_matrix + mirror_matrix.T))
        assert np.allclose(np.abs(vals), 1.0), "not an involution"
        Q = {s: vecs[:, np.isclose(vals, s)] for s in (1, -1)}
        W = {s: np.linalg.qr(jac_ref @ Q[s])[0] for s in (1, -1)}
        return cls(Q, W)

    def block(self, jac: np.ndarray, parity: int, *, oriented: bool = True) -> np.ndarray:
        """The block at ``jac``; ``oriented=False`` for its singular values only (at a singular
        block the image loses dimensions and has no orientation)."""
        w, r = np.linalg.qr(jac @ self.Q[parity])
        if not oriented:
            return r
        turn = np.linalg.det(self.W[parity].T @ w)
        assert abs(turn) > 0.5, f"the image of the block turned too far from the reference ({turn:.2f})"
        return np.diag([np.sign(turn)] + [1.0] * (r.shape[0] - 1)) @ r  # det keeps the reference's orientation


def mirror_matrix(signs: np.ndarray, perm: np.ndarray) -> np.ndarray:
    """The matrix of ``u -> signs * u[perm]``."""
    n = signs.size
    m = np.zeros((n, n))
    m[np.arange(n), perm] = signs
    return m


def symmetric_jacobian_at(scene, branch, gamma: float, mirror: np.ndarray) -> np.ndarray:
    """``F_u`` at the mirror-symmetric solution at ``gamma``: Newton restricted to the mirror's fixed
    subspace (regular there: a symmetry-breaking branch point makes only the odd block singular),
    from the symmetric part of the nearest stored point."""
    i = int(np.argmin(np.abs(branch.params["gamma"] - gamma)))
    p = scene.params(**{**branch.point(i).params, "gamma": gamma})
    res, jac = scene.jitted("residual", scene.problem.residual), scene.jitted("jacobian")
    vals, vecs = np.linalg.eigh(mirror)
    q = vecs[:, np.isclose(vals, 1.0)]
    u = 0.5 * (branch.point(i).u + mirror @ branch.point(i).u)
    for _ in range(30):
        f = np.asarray(res(u, p))
        if np.max(np.abs(f)) <= 1e-12:
            break
        u = u + q @ np.linalg.lstsq(np.asarray(jac(u, p)) @ q, -f, rcond=None)[0]
    assert np.max(np.abs(np.asarray(res(u, p)))) <= 1e-11, f"no symmetric solution at gamma = {gamma}"
    return np.asarray(jac(u, p))


def mirror_evidence(scene, branch, gamma: float, offset: float, mirror: np.ndarray) -> BlockEvidence:
    """:func:`block_evidence` with the blocks of ``mirror`` (its even block "in-plane", odd "out-of-plane"),
    from symmetric solutions (:func:`symmetric_jacobian_at`)."""
    jacs = [symmetric_jacobian_at(scene, branch, g, mirror) for g in (gamma - offset, gamma, gamma + offset)]
    blocks = MirrorBlocks.at(mirror, jacs[0])
    return BlockEvidence.of({name: (blocks.block(jacs[0], parity), blocks.block(jacs[1], parity, oriented=False),
                                    blocks.block(jacs[2], parity))
                             for name, parity in (("in-plane", 1), ("out-of-plane", -1))})
