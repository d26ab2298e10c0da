"""Keep numba's on-disk cache of the compiled kernels consistent across modules, and call a
loaded kernel without numba's type dispatch (:func:`entry_point`).

Numba caches each ``@njit(cache=True)`` function under a stamp of *its own* source file only: a
kernel that calls compiled functions of another module (``rig_kernel.rig_evaluate`` calls
``rollerrig.rig_model.contact.kernels.pairs.rig_pairs``) keeps the machine code of the old callee when only
the callee's module changes (numba documentation, "Cache invalidation"), which after an update would run
stale physics without a word. :func:`flush_stale` fingerprints the sources a module's kernels
depend on and flushes the module's cache entries when the fingerprint differs from the one of
the last flush, so they compile again on first use.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Iterable
from pathlib import Path
from types import ModuleType


def _dispatchers(module: ModuleType) -> list:
    """The cached compiled functions defined in ``module``."""
    found = []
    for value in vars(module).values():
        cache, py_func = getattr(value, "_cache", None), getattr(value, "py_func", None)
        owned = py_func is not None and py_func.__module__ == module.__name__
        if owned and cache is not None and cache.cache_path is not None:
            found.append(value)
    return found


def flush_stale(module: ModuleType, sources: Iterable[str | Path]) -> bool:
    """Flush the numba cache of ``module``'s kernels unless ``sources`` (the files they call into,
    besides the module itself) are unchanged since the last call; returns True if it flushed.
    A cache directory that cannot be written is left alone (numba then cannot cache either)."""
    kernels = _dispatchers(module)
    if not kernels:
        return False
    digest = hashlib.sha256()
    for source in sorted(str(s) for s in sources):
        digest.update(Path(source).read_bytes())
    fingerprint = digest.hexdigest()
    stamp = Path(kernels[0]._cache.cache_path) / f"{module.__name__.rsplit('.', 1)[-1]}.deps"
    try:
        if stamp.is_file() and stamp.read_text() == fingerprint:
            return False
        for kernel in kernels:
            kernel._cache.flush()
        stamp.parent.mkdir(parents=True, exist_ok=True)
        stamp.write_text(fingerprint)
    except OSError:
        return False
    return True


def entry_point(kernel: Callable) -> Callable:
    """The compiled entry point of ``kernel``'s only compiled signature: a call without numba's
    type dispatch (the typing of the 40-odd arrays of ``rig_kernel.rig_evaluate``'s arguments costs
    about 1 us per call, 9000 calls per simulated second). The arguments must keep the types of
    that signature (the model passes the same buffers every time); with several signatures, or
    none, ``kernel`` itself."""
    signatures = getattr(kernel, "signatures", [])
    if len(signatures) != 1:
        return kernel
    return kernel.overloads[signatures[0]].entry_point
