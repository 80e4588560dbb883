"""numba's disk cache, kept exact across the modules of a package.

numba stamps a cached function with the source of the one file that defines it: a
function that calls (and so compiles in) a function of another file keeps the old code
after that other file changes (numba/numba#1833). :func:`jit` stamps every function of
a package with the sources of all of the package's modules, and of the files named in
:data:`DEPENDS`, instead: changing any of them recompiles every function of the package,
and nothing else does. The cache's files stay where numba puts them (``__pycache__``
beside the module, or numba's user-wide or ``NUMBA_CACHE_DIR`` folder).
"""

from __future__ import annotations

import functools
import hashlib
from collections.abc import Callable
from pathlib import Path
from typing import Any, ClassVar

import numba
from numba.core import caching

import smcsim.result

# files outside a package whose values its compiled code freezes (the signal rows of the
# closed loop's buffer follow smcsim.result.SIGNALS)
DEPENDS: tuple[Path, ...] = (Path(smcsim.result.__file__).resolve(),)


@functools.cache
def package_stamp(folder: Path) -> str:
    """The SHA-256 of every module of the package in ``folder`` (``*.py``, by name) and of
    :data:`DEPENDS`: the stamp of each of its cached functions."""
    digest = hashlib.sha256()
    for path in [*sorted(Path(folder).glob("*.py")), *DEPENDS]:
        digest.update(path.name.encode() + b"\0")
        digest.update(path.read_bytes())
        digest.update(b"\0")
    return digest.hexdigest()


class _PackageStamped:
    """A cache locator whose source stamp is its file's package's (:func:`package_stamp`)."""

    _py_file: str

    def get_source_stamp(self) -> str:
        return package_stamp(Path(self._py_file).resolve().parent)


class _InTree(_PackageStamped, caching.InTreeCacheLocator):
    pass


class _UserWide(_PackageStamped, caching.UserWideCacheLocator):
    pass


class _UserProvided(_PackageStamped, caching.UserProvidedCacheLocator):
    pass


class _PackageImpl(caching.CompileResultCacheImpl):
    # numba's own order: NUMBA_CACHE_DIR, beside the module, the user-wide folder
    _locator_classes: ClassVar[list[type]] = [_UserProvided, _InTree, _UserWide]


class PackageCache(caching.FunctionCache):
    """numba's function cache, stamped with the package's sources."""

    _impl_class = _PackageImpl


def jit(**options: Any) -> Callable[[Callable], Callable]:
    """``numba.njit(**options)`` with a disk cache stamped by :func:`package_stamp`
    (``cache`` is implied, and may not be given)."""
    if "cache" in options:
        raise TypeError("jit caches every function; cache is not an option")

    def compile_(fn: Callable) -> Callable:
        dispatcher = numba.njit(**options)(fn)
        if hasattr(dispatcher, "enable_caching"):  # not under NUMBA_DISABLE_JIT
            dispatcher._cache = PackageCache(dispatcher.py_func)
        return dispatcher

    return compile_
