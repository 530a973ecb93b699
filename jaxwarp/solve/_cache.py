"""Compiled code on disk: the second run of a clip size starts at once.

Two caches under the user's cache directory, `$XDG_CACHE_HOME/jaxwarp/jax` (by default
`~/.cache/jaxwarp/jax`):

- JAX's persistent compilation cache (`enable_compilation_cache`), which keeps the XLA
  executables. JAX can only find an entry there by tracing and lowering the function first, and
  tracing the solve (optimistix, lineax and the energy in Python) takes seconds.
- The exported solves (`Exported`): each variant of a solve (its static arguments and the shapes
  of its inputs) is traced once, saved with `jax.export` as StableHLO under `exported/`, and
  loaded from there by the next process, which then skips the tracing: it only lowers that
  module (a fraction of a second) and finds the executable in JAX's cache. An entry's name is a
  hash of everything the traced module depends on: jaxwarp's version and the source of its
  package, the JAX and jaxlib versions, the backend, `XLA_FLAGS`, x64, the static arguments and
  the inputs' shapes and dtypes; a change in any of them makes a new entry.

The environment variable `JAXWARP_CACHE_DIR` moves the directory, and `JAXWARP_CACHE_DIR=off`
(or `0`, `none`, an empty value) turns both off. A cache directory the program has already given
JAX (`jax_compilation_cache_dir`) is left as it is; the exported solves then stay in jaxwarp's.
Nothing here raises: without a cache the solver only compiles again.
"""

from __future__ import annotations

import functools
import hashlib
import os
import tempfile
import threading
from typing import Any, Callable

__all__ = ["enable_compilation_cache", "cache_dir", "export_dir", "Exported", "variants",
           "release_variants", "ENV"]

ENV = "JAXWARP_CACHE_DIR"
_OFF = ("", "0", "off", "none", "false", "no")
_MIN_COMPILE_S = 0.5  # compiles shorter than this are not worth a disk entry
_SUFFIX = ".jaxexport"


def cache_dir() -> str | None:
    """Where jaxwarp keeps compiled code (None: turned off)."""
    if ENV in os.environ:
        v = os.environ[ENV].strip()
        return None if v.lower() in _OFF else os.path.abspath(os.path.expanduser(v))
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "jaxwarp", "jax")


def export_dir() -> str | None:
    """Where the exported solves are kept: `exported/` in `cache_dir()` (None: turned off)."""
    d = cache_dir()
    return None if d is None else os.path.join(d, "exported")


_DONE: list = []


def enable_compilation_cache() -> str | None:
    """Point JAX's persistent compilation cache at `cache_dir()` (once per process); the
    directory in use, or None when it is off. Never raises: without a cache the solver only
    compiles again."""
    if _DONE:
        return _DONE[0]
    import jax

    path = cache_dir()
    try:
        current = jax.config.jax_compilation_cache_dir
        if current:  # the program chose one: keep it
            path = current
        elif path is not None:
            os.makedirs(path, exist_ok=True)
            jax.config.update("jax_compilation_cache_dir", path)
            if jax.config.jax_persistent_cache_min_compile_time_secs > _MIN_COMPILE_S:
                jax.config.update("jax_persistent_cache_min_compile_time_secs", _MIN_COMPILE_S)
    except (OSError, AttributeError):
        path = None
    _DONE.append(path)
    return path


# --------------------------------------------------------------------------------------------
# Exported solves
# --------------------------------------------------------------------------------------------

_VARIANTS = [0]  # variants of the cached functions made in this process (traced or loaded)
# The most variants one `Exported` holds ready. Each compiled executable keeps about a thousand
# memory mappings, and the kernel allows a process 65530: a batch worker that meets many frame
# sizes would otherwise crash in LLVM after about 50 of them. An evicted variant reloads from
# the cache on disk when it is met again (well under a second).
MAX_READY = 12
_INSTANCES: list = []  # every `Exported`


def release_variants() -> None:
    """Let go of every compiled variant this process holds (`Exported.release` on each, then
    `jax.clear_caches()`), so that their executables' memory and mappings are freed; later
    calls load them again from the caches on disk. A process that meets many shapes over its
    life (the test suite) runs out of memory mappings otherwise."""
    import gc

    import jax

    for e in _INSTANCES:
        e.release()
    jax.clear_caches()
    gc.collect()


def variants() -> int:
    """How many variants of the solve functions this process has made ready: each one traced
    and compiled, or loaded from disk (a recompile counter)."""
    return _VARIANTS[0]


@functools.lru_cache(maxsize=1)
def _environment() -> str:
    """What every exported module depends on besides its own arguments."""
    import jax
    import jaxlib

    from .. import __version__

    pkg = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    src = hashlib.sha256()
    for base, dirs, files in os.walk(pkg):
        dirs[:] = sorted(d for d in dirs if not d.startswith((".", "__")))
        for f in sorted(files):
            if f.endswith(".py"):
                p = os.path.join(base, f)
                src.update(os.path.relpath(p, pkg).encode() + b"\0")
                with open(p, "rb") as fh:
                    src.update(fh.read() + b"\0")
    dev = jax.devices()[0]
    backend = dev.client
    parts = [f"jaxwarp {__version__} {src.hexdigest()}", f"jax {jax.__version__}",
             f"jaxlib {jaxlib.__version__}",
             f"{backend.platform} {backend.platform_version} {dev.device_kind} "
             f"{len(jax.devices())}",
             f"XLA_FLAGS={os.environ.get('XLA_FLAGS', '')}",
             f"x64={jax.config.jax_enable_x64}",
             f"matmul={jax.config.jax_default_matmul_precision}"]
    return "\n".join(parts)


def _signature(args) -> tuple:
    """(treedef, per leaf (shape, dtype, weak type)): what a jit specialises on."""
    import jax

    leaves, tree = jax.tree.flatten(args)
    sig = tuple((tuple(getattr(x, "shape", ())), str(getattr(x, "dtype", type(x).__name__)),
                 bool(getattr(x, "weak_type", False))) for x in leaves)
    return tree, sig


class Exported:
    """A jitted function whose variants are kept on disk as exported StableHLO.

    `Exported(name, fn, rebuild)(*args, **static)` is `fn(*args, **static)`, where `fn` is a
    `jax.jit` function whose keyword arguments are static (hashable, with a stable `repr`);
    `rebuild(leaves)` turns the leaves of its output back into its result. The first call of a variant loads it from `export_dir()`, or traces and exports it
    there; later calls reuse it, up to `MAX_READY` variants (the oldest is let go first). With the
    caches off it is `fn` itself.
    """

    def __init__(self, name: str, fn: Callable, rebuild: Callable[[tuple], Any]):
        self.name, self.fn, self.rebuild = name, fn, rebuild
        self._ready: dict[tuple, Callable] = {}
        self._lock = threading.Lock()
        _INSTANCES.append(self)

    def release(self) -> None:
        """Forget the variants made ready in this process (the next call loads them again)."""
        with self._lock:
            self._ready.clear()

    def __call__(self, *args, **static):
        return self._variant(args, static)[0](*args)

    def prepare(self, *args, **static) -> None:
        """Make the variant for these arguments ready (loaded or traced, and compiled: the
        executable found in JAX's cache or built) without running it."""
        self._variant(args, static)[1](*args)

    def _variant(self, args, static) -> tuple[Callable, Callable]:
        tree, sig = _signature(args)
        key = (tuple(sorted(static.items())), tree, sig)
        got = self._ready.get(key)
        if got is None:
            with self._lock:
                got = self._ready.get(key)
                if got is None:
                    got = self._ready[key] = self._make(args, static, tree, sig)
                    _VARIANTS[0] += 1
                    while len(self._ready) > MAX_READY:  # the oldest goes; it reloads from disk
                        self._ready.pop(next(iter(self._ready)))
        return got

    # -- making a variant ready ------------------------------------------------------------

    def _make(self, args, static, tree, sig) -> tuple[Callable, Callable]:
        """(call, compile) of one variant."""
        import jax

        fn = self.fn
        plain = (functools.partial(fn, **static),
                 lambda *a: fn.lower(*a, **static).compile())
        folder = export_dir()
        if folder is None or enable_compilation_cache() is None:
            return plain

        text = "\n".join([_environment(), self.name, repr(sorted(static.items())), str(tree),
                          repr(sig)])
        path = os.path.join(folder, f"{self.name}-{hashlib.sha256(text.encode()).hexdigest()[:32]}"
                                    f"{_SUFFIX}")
        exp = self._load(path)
        if exp is None:
            try:
                leaves0 = jax.tree.leaves(args)

                def flat(*leaves):
                    return tuple(jax.tree.leaves(fn(*jax.tree.unflatten(tree, leaves), **static)))

                exp = jax.export.export(jax.jit(flat))(*leaves0)
                self._save(path, exp.serialize())
            except Exception:  # a module that cannot be exported: compile it as it is
                return plain
        run = jax.jit(exp.call)
        rebuild = self.rebuild

        def call(*a):
            return rebuild(run(*jax.tree.leaves(a)))

        return call, lambda *a: run.lower(*jax.tree.leaves(a)).compile()

    @staticmethod
    def _load(path: str):
        if not os.path.isfile(path):
            return None
        import jax

        try:
            with open(path, "rb") as fh:
                return jax.export.deserialize(bytearray(fh.read()))
        except Exception:  # cut short or from another version: make it again
            try:
                os.remove(path)
            except OSError:
                pass
            return None

    @staticmethod
    def _save(path: str, data: bytes) -> None:
        folder = os.path.dirname(path)
        try:
            os.makedirs(folder, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=".partial-", suffix=_SUFFIX, dir=folder)
            try:
                with os.fdopen(fd, "wb") as fh:
                    fh.write(data)
                os.replace(tmp, path)  # whole or not at all, also with two runs at once
            except BaseException:
                os.remove(tmp)
                raise
        except OSError:
            pass  # a read-only cache: the solve still runs, the next run traces again
