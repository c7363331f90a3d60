r"""Kernels that a later process loads instead of tracing: ``jax.export`` programs on disk.

A jitted kernel's first call in a process traces its Python function to a jaxpr and lowers
the jaxpr to StableHLO; only then can the persistent compilation cache be asked for the
executable, since its key is a hash of that program; for a strip network's step kernel that
is a large part of a short job whose executables are all in the cache
(docs/findings/2026-12-22-exported-kernels.md). An :class:`ExportedKernel` keeps each lowered
program on disk (:func:`jax.export.export`, serialised) under a key made of what determines it:

* the problem's ``kernel_key``, a string whose author guarantees that two problems with equal
  keys trace to the same program (``None``: nothing is stored);
* the kernel's name, the values of its static arguments and the tree structure, shapes,
  dtypes and weak types of its array arguments;
* a digest of this package's sources, the versions of jax and jaxlib, the default backend and
  ``jax_enable_x64``.

A later process with the same key deserialises the program (milliseconds) and runs it as
``jax.jit(exported.call)``, whose lowering is a thin wrapper and whose compilation is a hit in
the persistent compilation cache. The process that wrote the file runs the same
``exported.call``, so a kernel's results do not depend on whether its file existed.

The source digests are taken once per process, at a package's first kernel: they describe the
code loaded, as long as its files are not edited while the process runs. A session that edits
and reloads modules (IPython's ``autoreload``) must run without a store (``set_store(None)``;
rodnet: ``RODNET_JAX_CACHE=off``) or restart, or a reloaded kernel may be given its old program.

Without a key, or without a store (:func:`set_store` ``(None)``, the default), a kernel is the
plain :func:`jax.jit` of its function; so it is when called on tracers (inside another
``jit``, ``vmap`` or ``jvp``), where it becomes part of the enclosing program, and for a
function that ``jax.export`` cannot serialise (a host callback). A file is written once and
atomically (a temporary file renamed onto its name), so a killed process leaves either no file
or a whole one; a file that cannot be read back is removed and the program exported again.

Usage::

    set_store("/path/to/dir")
    step = ExportedKernel(f, name="step", key=problem.kernel_key, static_argnames=("with_eigs",))
    step(x, y, with_eigs=True)
"""

from __future__ import annotations

import functools
import hashlib
import os
import tempfile
import threading
from collections.abc import Callable, Sequence
from typing import Any

import jax
import jaxlib

__all__ = ["ExportedKernel", "set_store", "store_dir", "source_digest"]

_STORE: list[str | None] = [None]
_LOCK = threading.Lock()


def set_store(path: str | None) -> None:
    """Keep exported programs in the directory ``path`` (created on first write); ``None``
    stores nothing (every kernel is a plain :func:`jax.jit`)."""
    _STORE[0] = None if path is None else os.fspath(path)


def store_dir() -> str | None:
    """The directory set by :func:`set_store`, or ``None``."""
    return _STORE[0]


_DIGESTS: dict[str, str] = {}


def source_digest(package_dir: str) -> str:
    """SHA-256 of the ``.py`` files under ``package_dir`` (paths and contents, sorted), computed
    once per process: a changed line of a package changes the keys of the kernels it traces."""
    digest = _DIGESTS.get(package_dir)
    if digest is None:
        h = hashlib.sha256()
        for root, dirs, files in os.walk(package_dir):
            dirs.sort()
            for name in sorted(f for f in files if f.endswith(".py")):
                path = os.path.join(root, name)
                h.update(os.path.relpath(path, package_dir).encode())
                with open(path, "rb") as fh:
                    h.update(fh.read())
        digest = _DIGESTS[package_dir] = h.hexdigest()
    return digest


def _environment() -> str:
    """What, besides the problem and the arguments, determines a lowered program."""
    return "|".join([source_digest(os.path.dirname(os.path.abspath(__file__))), jax.__version__,
                     jaxlib.__version__, jax.default_backend(), str(jax.config.read("jax_enable_x64"))])


def _leaf_type(leaf) -> tuple:
    """``(shape, dtype, weak_type)`` of an argument leaf: read off a JAX array directly (the
    common case, cheap on the hot path), else through :func:`jax.typeof` (NumPy arrays, scalars)."""
    try:
        return leaf.shape, leaf.dtype, leaf.weak_type
    except AttributeError:
        aval = jax.typeof(leaf)
        return tuple(aval.shape), aval.dtype, bool(getattr(aval, "weak_type", False))


def _signature(args: Sequence[Any], static: dict[str, Any]) -> tuple | None:
    """The abstract signature of a call, hashable: static values, tree structure, and per array
    leaf its shape, dtype and weak type; ``None`` when an argument is a tracer (the call is
    inside another transformation)."""
    leaves, tree = jax.tree_util.tree_flatten(tuple(args))
    if any(isinstance(leaf, jax.core.Tracer) for leaf in leaves):
        return None
    return tuple(sorted(static.items())), tree, tuple(_leaf_type(leaf) for leaf in leaves)


def _signature_text(signature: tuple) -> str:
    static, tree, leaves = signature
    return repr((list(static), str(tree), [(tuple(shape), str(dtype), bool(weak)) for shape, dtype, weak in leaves]))


class ExportedKernel:
    """``jax.jit(fun, static_argnames=...)`` whose lowered programs are kept on disk.

    Args:
        fun: the kernel, a JAX-traceable function of positional array arguments (pytrees)
            and keyword static arguments.
        name: the kernel's name in its store key (two kernels of one problem differ by it).
        key: the problem's ``kernel_key``; ``None`` stores nothing.
        static_argnames: the keyword arguments that are static (hashable Python values).

    Calling it with positional arrays and keyword statics returns what ``fun`` returns.
    """

    def __init__(self, fun: Callable, *, name: str, key: str | None, static_argnames: Sequence[str] = ()):
        self.name = name
        self.key = key
        self.static_argnames = tuple(static_argnames)
        self.jitted = jax.jit(fun, static_argnames=self.static_argnames)
        self._calls: dict[tuple, Callable] = {}

    def __call__(self, *args, **static):
        signature = self._stored_signature(args, static)
        if signature is None:
            # no store, or under an outer transformation (jit, vmap, jvp): the kernel is then
            # part of that trace
            return self.jitted(*args, **static)
        call = self._calls.get(signature)
        if call is None:
            with _LOCK:
                call = self._calls.get(signature)
                if call is None:
                    exported = self._exported(args, static, signature)
                    call = (functools.partial(self.jitted, **static) if exported is None
                            else jax.jit(exported.call))
                    self._calls[signature] = call
        return call(*args)

    def path_for(self, args: Sequence[Any], static: dict[str, Any]) -> str | None:
        """The file that holds (or would hold) the program for this call; ``None`` without a
        key or a store."""
        signature = self._stored_signature(args, static)
        return None if signature is None else self._path(signature)

    def _stored_signature(self, args, static) -> tuple | None:
        """The call's signature when its program is stored; ``None`` without a key or a store,
        or on tracers."""
        return None if self.key is None or store_dir() is None else _signature(args, static)

    def _path(self, signature: tuple) -> str:
        text = "\n".join([self.key, self.name, _signature_text(signature), _environment()])
        digest = hashlib.sha256(text.encode()).hexdigest()
        return os.path.join(store_dir(), f"{self.name}-{digest[:40]}.jaxexport")

    def _exported(self, args, static, signature: tuple) -> jax.export.Exported | None:
        """The stored program, or a new export written to the store; ``None`` if the function
        cannot be exported (e.g. a host callback in it): it then runs as the plain jit."""
        path = self._path(signature)
        try:
            with open(path, "rb") as fh:
                return jax.export.deserialize(bytearray(fh.read()))
        except FileNotFoundError:
            pass
        except Exception:  # a foreign or damaged file: export again over it
            _remove(path)
        try:
            exported = jax.export.export(self.jitted)(*args, **static)
            blob = exported.serialize()
        except Exception:  # not exportable; a genuine error in fun is raised by the plain jit
            return None
        _write_atomically(path, blob)
        return exported


def _remove(path: str) -> None:
    try:
        os.remove(path)
    except OSError:
        pass


def _write_atomically(path: str, blob: bytes | bytearray) -> None:
    """Write ``blob`` to ``path`` through a temporary file in the same directory renamed onto it
    (a reader sees no file or the whole one). A store that cannot be written (read-only, full)
    is skipped: the kernel still runs from the program in memory."""
    try:
        os.makedirs(os.path.dirname(path), exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=os.path.dirname(path), prefix=".tmp-", suffix=".jaxexport")
        try:
            with os.fdopen(fd, "wb") as fh:
                fh.write(blob)
            os.replace(tmp, path)
        except BaseException:
            _remove(tmp)
            raise
    except OSError:
        pass
