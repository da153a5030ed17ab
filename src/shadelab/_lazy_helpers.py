"""Inlined helper kernels get their Numba dispatcher when something needs one (used by _startup.py).

Most of shadelab's kernels are small helpers declared ``@njit(inline="always")``: Numba copies
their code into the kernels that call them, so machine code loaded from Numba's cache never
calls them.  Still, ``njit`` builds a Dispatcher for each at import (~120 us each: two
inspect.signature calls, a type object, a compile lock), ~70 of them, ~8-9 ms of a fresh
``shadelab render`` that never uses one.

install() makes ``numba.njit(..., inline="always")`` applied to a function of a shadelab module
return a _LazyDispatcher instead: it holds the function and the decorator, and builds the real
dispatcher (the same call njit would have made) the first time it is called or any attribute
is asked of it.  Before Numba compiles anything, materialize() (from _startup._before_compile)
builds every dispatcher still pending and puts it in place of its stand-in in the globals of
every shadelab module, so that Numba's compiler, which reads helpers from the caller's
globals, only ever sees real dispatchers, exactly as without this module.  Kernels loaded
from the cache and Python code calling a helper directly do not need that step.
"""
from __future__ import annotations

import sys

_pending: list["_LazyDispatcher"] = []
_original_njit = None


class _LazyDispatcher:
    """Stands for ``decorate(py_func)`` (a Numba Dispatcher) until that is first needed."""

    __slots__ = ("_py_func", "_decorate", "_real")

    def __init__(self, py_func, decorate):
        self._py_func = py_func
        self._decorate = decorate
        self._real = None

    def _dispatcher(self):
        if self._real is None:
            self._real = self._decorate(self._py_func)
        return self._real

    def __call__(self, *args, **kwargs):
        return self._dispatcher()(*args, **kwargs)

    def __getattr__(self, name):
        return getattr(self._dispatcher(), name)

    def __repr__(self):
        return f"<lazy dispatcher for {self._py_func.__module__}.{self._py_func.__qualname__}>"


def _njit(*args, **kwargs):
    decorate = _original_njit(*args, **kwargs)
    if args or kwargs.get("inline") != "always":
        return decorate                      # @njit, @njit("signature"), helpers Numba calls: as before

    def lazy(py_func):
        if (getattr(py_func, "__module__", None) or "").split(".")[0] != "shadelab":
            return decorate(py_func)
        stand_in = _LazyDispatcher(py_func, decorate)
        _pending.append(stand_in)
        return stand_in

    return lazy


def install() -> bool:
    """Route ``numba.njit`` through _njit (for modules imported from now on); False if not possible."""
    global _original_njit
    import numba
    from numba.core import decorators
    if _original_njit is not None:
        return True
    if getattr(numba, "njit", None) is not decorators.njit:
        return False
    _original_njit = decorators.njit
    numba.njit = decorators.njit = _njit
    return True


def materialize() -> None:
    """Before a compile: build every pending dispatcher and put it in place of its stand-in."""
    if not _pending:
        return
    for stand_in in _pending:
        stand_in._dispatcher()
    _pending.clear()
    for name, module in list(sys.modules.items()):
        if name.split(".")[0] != "shadelab" or module is None:
            continue
        space = vars(module)
        for key, value in list(space.items()):
            if type(value) is _LazyDispatcher:
                space[key] = value._dispatcher()
