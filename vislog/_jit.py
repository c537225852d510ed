"""numba's ``njit`` with its on-disk cache where the cache can be written, in memory otherwise.

numba caches a compiled kernel beside its source (``__pycache__``), else in the user's cache
(``~/.cache/numba``), or in ``NUMBA_CACHE_DIR`` where that is set. In an install where none of
these can be written (a read-only site-packages, a container's read-only home, a locked-down CI
runner) ``njit(cache=True)`` raises ``RuntimeError: cannot cache function ...: no locator
available`` when the module is imported. :func:`njit` asks numba's own locators first and, where
none can write, compiles in memory: the same machine code, only not kept for the next process
(the compile time is paid every run: about 15 s for the smoother's kernels). It says so once per
process on stderr, with the way out.

Only the modules that compile kernels import this one (the smoother's ``vislog.fusion._compiled``
and ``_compiled_frames``, the ensembles' ``vislog.sim._rk4_compiled``), inside the functions that
run them, so importing vislog never loads numba.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any, TypeVar

import numba

__all__ = ["NO_CACHE_MESSAGE", "njit"]

F = TypeVar("F", bound=Callable[..., Any])

NO_CACHE_MESSAGE = (
    "vislog: warning: numba cannot write its cache beside {file}, in the user's cache or in "
    "NUMBA_CACHE_DIR; compiling in memory (every run compiles again: set NUMBA_CACHE_DIR to a "
    "writable folder to keep the compiled code)"
)
_warned = False


def _cache_writable(fn: Callable[..., Any]) -> bool:
    """Whether one of numba's cache locators can write for ``fn``'s source file."""
    from numba.core.caching import FunctionCache

    try:
        FunctionCache(fn)
    except RuntimeError:  # "cannot cache function ...: no locator available for file ..."
        return False
    return True


def njit(**options: Any) -> Callable[[F], F]:
    """``numba.njit(cache=True, **options)``, or without the cache where none can be written.

    Parameters
    ----------
    **options
        numba's ``njit`` options (``fastmath``, ``nogil``, ``inline``, ...); ``cache`` is set
        here and must not be given.
    """
    if "cache" in options:
        raise TypeError("vislog._jit.njit sets cache itself")

    def decorate(fn: F) -> F:
        global _warned
        cache = _cache_writable(fn)
        if not cache and not _warned:
            _warned = True
            print(NO_CACHE_MESSAGE.format(file=fn.__code__.co_filename), file=sys.stderr)
        return numba.njit(cache=cache, **options)(fn)

    return decorate
