"""The package's numba decorator, with an on-disk cache keyed by content.

numba's own ``cache=True`` keys a function's machine code on the function's file alone.
A caller compiled against a callee in another file (the integrator against the muscle
kernel, a LeafSystem's kernel against the physics) then keeps the old callee's code
after the callee is edited, because the caller's file did not change. :func:`jit`
keys it on the caller's file *and* every package module that file imports, directly
or through others, and on the versions of the package, numba, NumPy and Drake
(:func:`drake_jump.util.cache.content_key`): any edit or upgrade below a function
recompiles it, and nothing else does. The code is kept in
``$DRAKE_JUMP_CACHE/numba`` (see :mod:`drake_jump.util.cache`).

It is numba's own cache with a locator of ours (numba's cache locators say where a
function's cache lives and which stamp its index must match; see
:mod:`numba.core.caching`). When the folder cannot be written, functions are compiled in
each process instead.
"""

from __future__ import annotations

import os

import numba
from numba.core.caching import CompileResultCacheImpl, FunctionCache, _CacheLocator

from drake_jump.util.cache import cache_folder, content_key

OPTIONS = {"fastmath": False, "nogil": True}
"""The numba options of every compiled function of the package (strict IEEE arithmetic,
and the GIL released so that threads simulate side by side)."""


class ContentLocator(_CacheLocator):
    """A numba cache locator for ``$DRAKE_JUMP_CACHE/numba``, stamped with the
    :func:`~drake_jump.util.cache.content_key` of the function's file."""

    def __init__(self, py_func, py_file):
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        self._cache_path = str(cache_folder("numba") / self.get_suitable_cache_subpath(py_file))
        self._stamp = content_key(py_file)

    def get_cache_path(self):
        return self._cache_path

    def get_source_stamp(self):
        return self._stamp

    def get_disambiguator(self):
        return str(self._lineno)

    @classmethod
    def from_function(cls, py_func, py_file):
        if not os.path.isfile(py_file):
            return None
        try:
            locator = cls(py_func, py_file)
            locator.ensure_cache_path()
        except OSError:
            return None
        return locator


class _ContentCacheImpl(CompileResultCacheImpl):
    _locator_classes = [ContentLocator]


class ContentCache(FunctionCache):
    """numba's function cache with :class:`ContentLocator` as its only locator."""

    _impl_class = _ContentCacheImpl


def jit(function):
    """``numba.njit`` with :data:`OPTIONS`, cached on disk by content (module docstring)."""
    dispatcher = numba.njit(**OPTIONS)(function)
    try:
        cache = ContentCache(dispatcher.py_func)
    except RuntimeError:  # no locator: the cache folder cannot be written
        return dispatcher
    dispatcher._cache = cache  # what Dispatcher.enable_caching() sets, with this cache
    return dispatcher
