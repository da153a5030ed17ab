"""Loading Numba's cached kernels without the work that only a later compile needs (used by _startup.py).

When Numba 0.6x loads a kernel from its on-disk cache it does three things that running the
kernel never needs:

1. it parses the kernel's *bitcode* (a second copy of the code, kept so that a function compiled
   later can inline it) into an LLVM module: 3-6 ms per kernel;
2. it lists every symbol of that module through llvmlite's C API, to know which names the JIT
   engine defines: ~1.5 ms per kernel;
3. it imports the module of every function inlined into the kernel, to hand that module's
   globals to the kernel's environments: for Numba's own array implementations that is
   numba.np.arrayobj, numba.np.arraymath and numba.np.npyimpl, ~30-50 ms in all.  Code compiled
   in nopython mode never reads those globals (only object mode does).

install() defers all three, in this process only, without changing what any later compile sees:

- the bitcode is parsed when something first asks for the module to link with
  (CPUCodeLibrary._get_module_for_linking), which only a compile does;
- the engine learns a cached kernel's symbols from its machine code instead (the symbol table
  of the ELF object Numba cached, read with struct: microseconds); "is this symbol defined?"
  answers yes from those, and before it ever answers no, the deferred modules are parsed and
  scanned exactly as Numba does, so a no is the same no;
- an environment of a Numba module that is not imported yet starts with a stand-in globals
  dict ({'__name__': module}); materialize() (called before the first compile, from _startup)
  imports those modules and fills the same dict objects in place.

Two more things a fresh process does before its first kernel runs, also deferred or cached:

- Numba's runtime (NRT) compiles its own few LLVM functions (NRT_incref...) in every process
  (~15-20 ms, most of it LLVM setting up its optimizer).  nrt_object_cache() keeps their
  object code in a file beside the kernels' cache, named by a hash of the Python, Numba and
  llvmlite versions and of the CPU Numba compiles for (Codegen.magic_tuple), and loads it
  the way a cached kernel is loaded; a missing or unreadable file is compiled and written
  as before.
- Numba's typeof() of an ndarray first checks isinstance(value, np.ma.MaskedArray), which
  imports numpy.ma (~10 ms).  No array can be a MaskedArray before numpy.ma is imported, so the
  check is skipped until then.

Object code that is not 64-bit little-endian ELF (not Linux x86-64/aarch64) is loaded the normal
way.  Each patch checks that the internals it replaces look as expected and otherwise leaves
Numba alone.
"""
from __future__ import annotations

import hashlib
import os
import pickle
import struct
import sys
import tempfile

_pending: list = []                 # libraries whose bitcode is not parsed yet
_stand_in_envs: list = []           # (globals dict, module name) of environments with stand-in globals


def elf_defined_symbols(obj: bytes) -> set[str] | None:
    """Names of the symbols an ELF64 little-endian relocatable object defines; None if not one.

    obj: the object file's bytes (Numba's cached machine code).  Defined = not SHN_UNDEF, with a
    name, and not the symbol of a section or of the source file (STT_SECTION, STT_FILE).
    """
    if len(obj) < 64 or obj[:4] != b"\x7fELF" or obj[4] != 2 or obj[5] != 1:
        return None
    shoff, = struct.unpack_from("<Q", obj, 0x28)
    shentsize, shnum = struct.unpack_from("<HH", obj, 0x3A)
    if shentsize != 64 or shoff + shnum * 64 > len(obj):
        return None
    sections = [struct.unpack_from("<IIQQQQIIQQ", obj, shoff + 64 * i) for i in range(shnum)]
    names: set[str] = set()
    for (_n, sh_type, _f, _a, offset, size, link, _i, _al, entsize) in sections:
        if sh_type != 2 or entsize != 24 or link >= shnum:         # SHT_SYMTAB
            continue
        str_off, str_size = sections[link][4], sections[link][5]
        strtab = obj[str_off:str_off + str_size]
        for st_name, st_info, _other, st_shndx, _value, _size in struct.iter_unpack(
                "<IBBHQQ", obj[offset:offset + size]):
            if st_name and st_shndx != 0 and st_info & 0xF not in (3, 4):
                names.add(strtab[st_name:strtab.index(b"\0", st_name)].decode())
    return names


def _materialize_library(lib) -> None:
    """Parse a deferred library's bitcode and give its symbols to the engine, as Numba's load does."""
    import llvmlite.binding as ll
    bitcode = lib.__dict__.pop("_shadelab_bitcode", None)
    if bitcode is None:
        return
    lib._shared_module = ll.parse_bitcode(bitcode)
    lib._codegen._engine._load_defined_symbols(lib._shared_module)


def _flush_pending() -> None:
    while _pending:
        _materialize_library(_pending.pop())


def materialize() -> None:
    """Before a compile: parse every deferred module, fill every stand-in environment."""
    _flush_pending()
    import importlib
    while _stand_in_envs:
        globals_dict, modname = _stand_in_envs.pop()
        globals_dict.update(importlib.import_module(modname).__dict__)


def install() -> bool:
    """Install the deferrals described in the module docstring; False (and nothing changed) if
    Numba's internals are not the expected ones."""
    from numba.core import codegen, environment
    lib_cls, engine_cls = getattr(codegen, "CPUCodeLibrary", None), getattr(codegen, "JitEngine", None)
    needed = [(lib_cls, "_unserialize"), (lib_cls, "_get_module_for_linking"),
              (lib_cls, "_set_compiled_object"), (lib_cls, "_finalize_final_module"),
              (engine_cls, "is_symbol_defined"), (engine_cls, "_load_defined_symbols"),
              (environment, "_rebuild_env"), (environment, "lookup_environment"),
              (environment, "Environment")]
    if any(owner is None or not hasattr(owner, name) for owner, name in needed):
        return False
    original_unserialize = lib_cls._unserialize.__func__
    original_for_linking = lib_cls._get_module_for_linking
    original_is_defined = engine_cls.is_symbol_defined
    original_rebuild_env = environment._rebuild_env

    def _unserialize(cls, codegen_, state):
        name, kind, data = state
        symbols = elf_defined_symbols(data[0]) if kind == "object" else None
        if symbols is None:
            return original_unserialize(cls, codegen_, state)
        object_code, shared_bitcode = data
        self = codegen_.create_library(name)
        self.enable_object_caching()
        self._set_compiled_object(object_code)
        self._shadelab_bitcode = shared_bitcode          # parsed by _get_module_for_linking
        self._finalize_final_module()
        engine = self._codegen._engine
        engine._defined_symbols |= symbols
        _pending.append(self)
        return self

    def _get_module_for_linking(self):
        if "_shadelab_bitcode" in self.__dict__:
            _materialize_library(self)
        return original_for_linking(self)

    def is_symbol_defined(self, name):
        if original_is_defined(self, name):
            return True
        if _pending:
            _flush_pending()
            return original_is_defined(self, name)
        return False

    def _rebuild_env(modname, consts, env_name):
        env = environment.lookup_environment(env_name)
        if env is not None:
            return env
        if not (isinstance(modname, str) and modname.startswith("numba.") and modname not in sys.modules):
            return original_rebuild_env(modname, consts, env_name)
        globals_dict = {"__name__": modname}
        env = environment.Environment(globals_dict)
        env.consts[:] = consts
        env.env_name = env_name
        environment.Environment._memo[env_name] = env
        _stand_in_envs.append((globals_dict, modname))
        return env

    # Cached kernels pickle their environments as a call to numba.core.environment._rebuild_env;
    # under its own name the stand-in builder would be pickled by value (Numba uses cloudpickle
    # for functions it cannot import), into every cache file this process writes.
    _rebuild_env.__module__, _rebuild_env.__qualname__ = environment.__name__, "_rebuild_env"

    lib_cls._unserialize = classmethod(_unserialize)
    lib_cls._get_module_for_linking = _get_module_for_linking
    engine_cls.is_symbol_defined = is_symbol_defined
    environment._rebuild_env = _rebuild_env
    return True


def _nrt_cache_file(codegen_, cache_dir: str) -> str:
    import llvmlite
    import numba
    key = repr((sys.version, numba.__version__, llvmlite.__version__, codegen_.magic_tuple()))
    return os.path.join(cache_dir, f"numba-nrt-{hashlib.sha1(key.encode()).hexdigest()[:16]}.nbo")


def nrt_object_cache(cache_dir: str) -> bool:
    """Make rtsys.initialize load the NRT library's object code from cache_dir (see the module
    docstring); False (nothing changed) if Numba's NRT set-up is not the expected one."""
    from numba.core.runtime import nrtdynmod
    original = getattr(nrtdynmod, "compile_nrt_functions", None)
    if original is None or not hasattr(nrtdynmod, "create_nrt_module"):
        return False

    def compile_nrt_functions(ctx):
        codegen_ = ctx.codegen()
        path = _nrt_cache_file(codegen_, cache_dir)
        try:
            with open(path, "rb") as f:
                state = pickle.load(f)
            return codegen_.unserialize_library(state)
        except Exception:  # noqa: BLE001 - missing, partial or foreign file: compile it as Numba does
            pass
        ir_mod, library = nrtdynmod.create_nrt_module(ctx)
        library.enable_object_caching()
        library.add_ir_module(ir_mod)
        library.finalize()
        try:
            os.makedirs(cache_dir, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=".nrt-", dir=cache_dir)
            with os.fdopen(fd, "wb") as f:
                pickle.dump(library.serialize_using_object_code(), f, protocol=pickle.HIGHEST_PROTOCOL)
            os.replace(tmp, path)
        except Exception:  # noqa: BLE001 - a read-only folder: just not cached
            pass
        return library

    nrtdynmod.compile_nrt_functions = compile_nrt_functions
    return True


def skip_masked_array_check() -> bool:
    """typeof(ndarray) without importing numpy.ma first (see the module docstring)."""
    import numpy as np
    from numba.core.typing import typeof
    original = typeof.typeof_impl.dispatch(np.ndarray)
    if getattr(original, "__name__", "") != "_typeof_ndarray" or not hasattr(typeof, "_typeof_ndarray"):
        return False

    def _typeof_ndarray(val, c):
        if "numpy.ma" in sys.modules:
            return original(val, c)
        return _typeof_plain_ndarray(val, c)

    def _typeof_plain_ndarray(val, c):            # numba.core.typing.typeof._typeof_ndarray, less the check
        from numba.core import errors, types
        from numba.np import numpy_support
        try:
            dtype = numpy_support.from_dtype(val.dtype)
        except errors.NumbaNotImplementedError:
            raise errors.NumbaValueError(f"Unsupported array dtype: {val.dtype}") from None
        return types.Array(dtype, val.ndim, numpy_support.map_layout(val), readonly=not val.flags.writeable)

    typeof.typeof_impl.register(np.ndarray)(_typeof_ndarray)
    return True
