"""Faster start-up for the ``shadelab`` command (installed by cli.py only; importing shadelab never does this).

A fresh process spends most of its time to first image loading Numba's cached kernels, and
most of that is not the kernels.  Before the first cached kernel is loaded, Numba 0.6x

1. refreshes its typing and lowering registries (numba.core.cpu.load_additional_registries):
   it imports ~40 implementation modules (numba.cpython.*, numba.np.random, numba.typed,
   numba.experimental, cffi and pycparser...) that only the *compiler* needs (~0.1-0.15 s);
2. through those, imports numba.np.arraymath, whose module-level ``_HAVE_BLAS = _check_blas()``
   imports scipy.linalg (and numpy.f2py, scipy's array-API layer...) just to learn whether
   np.correlate/np.convolve may call BLAS (~0.25-0.3 s).  No shadelab kernel uses BLAS.

fast_cache_loads() changes these things, in this process only:

- Python's cyclic garbage collector is switched off: importing Numba and unpickling kernels
  allocate ~100k objects, which costs a fresh process 40-70 ms of collections that find
  next to no garbage (frames free their big arrays by reference counting).  It is switched
  back on at the first cache miss, before Numba compiles anything (compiling makes garbage).

- ``import numba`` runs without three imports it makes only in case (_import_numba_lean):
  - PyYAML (~15 ms) when there is no .numba_config.yaml here to read (the only use Numba has
    for it); numba.core.config then gets a stand-in that imports yaml when first used, so a
    config file that appears later is still read as before;
  - SciPy (~10 ms, when installed), which numba/__init__.py imports only to refuse SciPy < 1.0
    (numba.np.linalg imports what it needs from SciPy itself, when a kernel first needs it);
  - importlib.metadata (~15-20 ms), which numba.core.entrypoints imports for init_all(): it
    gets a stand-in that imports the real module when first used.

- Cache.load_overload initialises only what running cached machine code needs (the NRT,
  rtsys.initialize) instead of the full registry refresh.  A cache miss still compiles
  through the normal path, and Numba's compiler refreshes the registries itself
  (CompilerBase.__init__), so a cold cache works as before.  A load that raises is retried
  the normal way.
- While a cached kernel loads, ``import scipy.linalg.cython_blas`` fails fast (None in
  sys.modules), so if unpickling a kernel's environment imports numba.np.arraymath, its BLAS
  check does not pull in scipy.linalg; afterwards arraymath._HAVE_BLAS is replaced by a lazy
  truth value that runs the real check the first time the compiler asks (typing
  np.correlate/np.convolve), so compiled code is the same as without this module.  BLAS
  calls in machine code (np.dot...) resolve scipy's functions when first called, in C
  (numba/_helperlib), so cached code would not need scipy.linalg at load time either.

- A kernel's on-disk cache (Dispatcher.enable_caching: FunctionCache, which locates and
  checks its cache folder) is set up when the kernel is first compiled or loaded, not when
  its module is imported.  Most of shadelab's ~80 kernels are helpers inlined into the few
  that run, so a render never touches their caches (~10-15 ms).

- Numba's extension entry points (numba.core.entrypoints.init_all, which reads every installed
  package's metadata: ~5 ms) are looked up before the first compile, not before the first
  cache load of a kernel with an on-disk cache.

- Numba's thread pool is launched under a threading lock instead of a multiprocessing one.
  Under the "fork" start method Numba takes a multiprocessing RLock around launching its
  threads, for processes forked from this one; importing multiprocessing and its
  synchronize module costs ~2.5 ms, and the command forks nothing.

- _lazy_libraries: a cached kernel's bitcode, its symbol list and the imports of Numba modules
  behind its environments wait until something compiles; the NRT's own functions are loaded
  from a file beside the first kernel's cache instead of compiled; typeof(ndarray) does not
  import numpy.ma (see that module).

- _lazy_helpers: helpers declared ``@njit(inline="always")`` get their dispatcher when first
  used or before a compile, not at import (~70 of them, ~8 ms; see that module).

Before Numba compiles anything in this process (a cache miss, or a kernel without a cache,
compiled on its first call or eagerly from a signature),
_before_compile() undoes the deferrals: the garbage collector is on again, the extension
entry points are loaded, deferred modules are parsed and stand-in environments filled.

SHADELAB_NO_FAST_START=1 turns this off (for comparisons and debugging).
"""
from __future__ import annotations

import gc
import os
import sys

from . import _lazy_helpers, _lazy_libraries

_BLAS_MODULE = "scipy.linalg.cython_blas"
_installed = False


class _LazyHaveBlas:
    """numba.np.arraymath._HAVE_BLAS, evaluated (by Numba's own check) on first use."""

    def __init__(self, check):
        self._check = check
        self._value = None

    def __bool__(self) -> bool:
        if self._value is None:
            self._value = bool(self._check())
        return self._value

    def __repr__(self) -> str:
        return f"<lazy _HAVE_BLAS: {'unknown' if self._value is None else self._value}>"


def _fix_have_blas() -> None:
    am = sys.modules.get("numba.np.arraymath")
    if am is not None and getattr(am, "_HAVE_BLAS", None) is False and hasattr(am, "_check_blas"):
        am._HAVE_BLAS = _LazyHaveBlas(am._check_blas)


class _LazyModule:
    """A module imported on first attribute access (also while it stands in sys.modules itself)."""

    def __init__(self, name: str):
        self._name = name

    def __getattr__(self, attr):
        if attr.startswith("__"):              # the import system's probes (__spec__...): not an import
            raise AttributeError(attr)
        import importlib
        if sys.modules.get(self._name) is self:
            del sys.modules[self._name]
        return getattr(importlib.import_module(self._name), attr)


class _LazyFunctionCache:
    """A Dispatcher's FunctionCache, created on first use (then the dispatcher holds the real one)."""

    def __init__(self, dispatcher, make):
        self._dispatcher = dispatcher
        self._make = make

    def __getattr__(self, attr):
        real = self._make(self._dispatcher.py_func)
        self._dispatcher._cache = real
        return getattr(real, attr)


def _lazy_enable_caching() -> None:
    from numba.core import caching, dispatcher
    cls = getattr(dispatcher, "Dispatcher", None)
    if cls is None or not hasattr(caching, "FunctionCache") or not hasattr(cls, "enable_caching"):
        return

    def enable_caching(self):
        self._cache = _LazyFunctionCache(self, caching.FunctionCache)

    cls.enable_caching = enable_caching


def _import_numba_lean() -> None:
    """Import numba without PyYAML, SciPy and importlib.metadata (see the module docstring)."""
    if "numba" in sys.modules:
        return
    import importlib.util
    blocked = {}                                     # name -> what stands in sys.modules meanwhile
    no_config = not os.path.exists(".numba_config.yaml")
    have_yaml = no_config and "yaml" not in sys.modules and importlib.util.find_spec("yaml") is not None
    if no_config and "yaml" not in sys.modules:
        blocked["yaml"] = None                       # numba.core.config: "import yaml" -> ImportError
    if "scipy" not in sys.modules:
        blocked["scipy"] = None                      # numba/__init__.py: "import scipy" -> ImportError
    if "importlib.metadata" not in sys.modules:
        blocked["importlib.metadata"] = _LazyModule("importlib.metadata")
    sys.modules.update(blocked)
    try:
        import numba.core.config as config
        import numba.core.entrypoints  # noqa: F401 - imported by numba anyway; holds the stand-in
    finally:
        for name, stand_in in blocked.items():
            if sys.modules.get(name, 0) is stand_in:
                del sys.modules[name]
    if have_yaml and getattr(config, "_HAVE_YAML", None) is False:
        config.yaml = _LazyModule("yaml")
        config._HAVE_YAML = True


def fast_cache_loads() -> bool:
    """Install the changes described in the module docstring; True if installed (idempotent)."""
    global _installed
    if _installed:
        return True
    if os.environ.get("SHADELAB_NO_FAST_START"):
        return False
    gc.disable()                       # (on again below if this returns False)
    try:
        _import_numba_lean()
        from numba.core import caching
        from numba.core.runtime import rtsys
    except ImportError:
        gc.enable()
        return False
    cache_cls = caching.Cache
    original = cache_cls.load_overload
    if not (hasattr(cache_cls, "_load_overload") and hasattr(rtsys, "initialize")):
        gc.enable()
        return False     # a Numba whose internals differ: leave it alone

    nrt_cache_set = []              # the NRT's object code is kept beside the first kernel's cache

    def load_overload(self, sig, target_context):
        blocked = _BLAS_MODULE not in sys.modules
        if blocked:
            sys.modules[_BLAS_MODULE] = None          # "import scipy.linalg.cython_blas" -> ImportError
        try:
            if not nrt_cache_set and getattr(self, "_cache_path", None):
                nrt_cache_set.append(_lazy_libraries.nrt_object_cache(self._cache_path))
            rtsys.initialize(target_context)
            cres = self._load_overload(sig, target_context)
        except Exception:  # noqa: BLE001 - anything unexpected: the normal path, registries and all
            if blocked:
                _unblock()
                blocked = False
            _before_compile()
            return original(self, sig, target_context)
        finally:
            if blocked:
                _unblock()
        if cres is None:
            _before_compile()                           # a cache miss: Numba compiles next
        return cres

    def _unblock():
        if sys.modules.get(_BLAS_MODULE, 0) is None:
            del sys.modules[_BLAS_MODULE]
        _fix_have_blas()

    cache_cls.load_overload = load_overload
    _lazy_enable_caching()
    _defer_entry_points(caching.NullCache)
    _thread_lock_for_thread_launch()
    _lazy_libraries.install()
    _lazy_libraries.skip_masked_array_check()
    _lazy_helpers.install()
    _installed = True
    return True


def _before_compile() -> None:
    """Undo the deferrals before Numba compiles anything (see the module docstring)."""
    gc.enable()
    from numba.core import entrypoints
    entrypoints.init_all()
    _lazy_libraries.materialize()
    _lazy_helpers.materialize()


def _thread_lock_for_thread_launch() -> None:
    """numba.np.ufunc.parallel: launch the thread pool under a threading lock (see the module docstring)."""
    import threading
    parallel = sys.modules.get("numba.np.ufunc.parallel")
    if parallel is not None and getattr(parallel, "_backend_init_process_lock", 0) is None \
            and hasattr(parallel, "_set_init_process_lock"):
        parallel._backend_init_process_lock = threading.RLock()


def _defer_entry_points(null_cache_cls) -> None:
    """Dispatchers with an on-disk cache: entry points at the first compile (_before_compile).
    Dispatchers without one call _before_compile before they compile, lazily or eagerly
    (njit("signature") calls Dispatcher.compile directly)."""
    from numba.core import dispatcher
    cls = getattr(dispatcher, "Dispatcher", None)
    original = getattr(cls, "_compilation_chain_init_hook", None)
    original_compile = getattr(cls, "compile", None)
    if original is None or original_compile is None:
        return

    def uncached(self):
        cache = getattr(self, "_cache", None)
        return cache is None or isinstance(cache, null_cache_cls)

    def _compilation_chain_init_hook(self):
        if uncached(self):
            _before_compile()                 # no cache: this call compiles
            original(self)

    def compile(self, sig):
        if uncached(self):
            _before_compile()
        return original_compile(self, sig)

    cls._compilation_chain_init_hook = _compilation_chain_init_hook
    cls.compile = compile
