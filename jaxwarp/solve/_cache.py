"""The persistent JAX compilation cache: the second run of a clip size starts at once.

The solve of one block shape compiles for seconds. JAX can keep compiled code on disk; this
turns that on under the user's cache directory, `$XDG_CACHE_HOME/jaxwarp/jax` (by default
`~/.cache/jaxwarp/jax`). The environment variable `JAXWARP_CACHE_DIR` moves it, and
`JAXWARP_CACHE_DIR=off` (or `0`, `none`, an empty value) turns it off. A cache directory the
program has already given JAX (`jax_compilation_cache_dir`) is left as it is.
"""

from __future__ import annotations

import os

__all__ = ["enable_compilation_cache", "cache_dir", "ENV"]

ENV = "JAXWARP_CACHE_DIR"
_OFF = ("", "0", "off", "none", "false", "no")
_MIN_COMPILE_S = 0.5  # compiles shorter than this are not worth a disk entry


def cache_dir() -> str | None:
    """Where jaxwarp keeps compiled code (None: turned off)."""
    if ENV in os.environ:
        v = os.environ[ENV].strip()
        return None if v.lower() in _OFF else os.path.abspath(os.path.expanduser(v))
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "jaxwarp", "jax")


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
