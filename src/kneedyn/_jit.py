"""The Numba decorators kneedyn compiles its physics with, and a guard for their on-disk cache.

``cache=True`` keeps compiled code between processes; ``error_model="numpy"`` lets a division
by zero give inf/nan (caught by the solvers' finiteness checks) instead of raising, which keeps
the hot loop free of Python exception checks. No ``fastmath``: results stay bit-reproducible.
``nogil=True``: the compiled solvers release the GIL, so a sweep's runs execute in parallel on
the threads of one process (a threaded Dask worker) as well as on worker processes.

How the compiled code is composed (docs/performance.md, "The first compile"): the kernels that
Python calls (:data:`jit`) call the physics compiled as functions of their own, which LLVM
inlines (:data:`jit_inner`, ``forceinline``); only the smallest helpers are inlined by Numba
itself (:data:`jit_ir`), since Numba copies an inlined function's IR afresh at every call site;
a cold path's big operation is compiled once into machine code of its own, which its callers
call by its symbol (:data:`jit_cold`, :class:`_ColdLibrary`), so that no kernel holds a copy of
it; a cold path most runs never take (the contact events) is compiled only when a call first
reaches it, and its callers read its address from a slot (:data:`jit_lazy`), so one kernel serves
models with and without it. An inlined function emits no machine code of its own
(:class:`_LinkedLibrary`): its callers link its IR. Every kneedyn function compiles without LLVM's loop vectorizer and at optimization
level 1 (:class:`_Compiler`).

**Borrowed arrays.** A call from one kneedyn function to another compiles the callee for its
arguments with every literal as its plain type and, for a function only compiled code calls,
every array as a :class:`BorrowedArray`, whose references Numba does not count, and every named
tuple of them as a :class:`BorrowedTuple` (:class:`_Dispatcher`): one specialisation of each
callee however its callers hold their arrays, no reference-count code for the tables a solver
passes down its call tree (it was a third of the kernels' unoptimized code: docs/performance.md,
"Session 16"), and each table passed as one pointer rather than field by field (a ``System``
was 250 arguments: "Session 17").

**Loading is not compiling.** A warm process loads its kernels from the cache without importing
Numba's lowering registries (:class:`_FunctionCache`): only a compile needs them.

**The cache guard.** Numba checks a cached function against its own source file only, while a
kernel's machine code holds the functions it calls from other files: after an edit to, say, the
ligament law, the stepper's cached code would still hold the old law. So each module with
compiled code gets a digest of its source and of every package module it imports, directly or
not (its dependencies: the only places its compiled code can take functions and constants
from); when the digest differs from the one stamped beside the module's cache files, those
files alone are deleted, before any of them can be loaded. An edit to a module no compiled
module imports (the CLI, the studies, the plots, the presets) discards nothing.
"""

from __future__ import annotations

import ctypes
import hashlib
import importlib
import inspect
import os
import re
import sys
import threading
from functools import lru_cache
from pathlib import Path
from types import MappingProxyType

from numba.core import cgutils
from numba.core import config as numba_config
from numba.core import errors, types, typing
from llvmlite import binding as ll
from llvmlite import ir as llvm_ir
from llvmlite.ir.values import ArgumentAttributes
from numba.core.caching import CompileResultCacheImpl, FunctionCache
from numba.core.codegen import JITCodeLibrary
from numba.core.compiler import Compiler, Flags
from numba.core.datamodel.models import ArrayModel, OpaqueModel, TupleModel
from numba.core.registry import CPUDispatcher, cpu_target
from numba.core.runtime import rtsys
from numba.core import imputils
from numba.core.datamodel.packer import _flatten
from numba.core.imputils import lower_builtin
from numba.core.typing.typeof import typeof_impl
from numba.extending import lower_cast, register_model

_PKG = Path(__file__).resolve().parent
_NAME = __name__.rpartition(".")[0]  # "kneedyn"


@lru_cache(maxsize=None)
def _module_file(module: str) -> Path | None:
    """The source file of package module ``module`` (dotted, absolute), or None (looked up once
    per process: the guard asks for each module many times)."""
    if module != _NAME and not module.startswith(_NAME + "."):
        return None
    rel = Path(*module.split(".")[1:])
    for p in (_PKG / rel.with_suffix(".py"), _PKG / rel / "__init__.py"):
        if p.is_file():
            return p
    return None


def _package_of(module: str, path: Path) -> str:
    return module if path.name == "__init__.py" else module.rpartition(".")[0]


_IMPORT = re.compile(rb"^[ \t]*(?:from[ \t]+(\.*[\w.]*)[ \t]+import[ \t]+(\([^)]*\)|[^\n#]*)|import[ \t]+([^\n#]*))", re.M)


@lru_cache(maxsize=None)
def _imports(module: str) -> frozenset[str]:
    """The package modules ``module`` imports (relative or absolute, at any depth of its code).
    A regular expression over the import statements, not a parse: every kneedyn process runs
    this at import time (a parse of the dependencies took 85 ms, this a few)."""
    path = _module_file(module)
    if path is None:
        return frozenset()
    out: set[str] = set()
    package = _package_of(module, path)
    for m in _IMPORT.finditer(path.read_bytes()):
        if m.group(3) is not None:  # import a.b, c as d
            out.update(part.split()[0] for part in m.group(3).decode().split(",") if part.strip())
            continue
        source = m.group(1).decode()
        level = len(source) - len(source.lstrip("."))
        name = source[level:]
        if level:
            base = package.rsplit(".", level - 1)[0] if level > 1 else package
            target = f"{base}.{name}" if name else base
        else:
            target = name
        out.add(target)
        for part in m.group(2).decode().strip("()").replace("\n", " ").split(","):  # ``from . import x``: x may be a module
            if part.split():
                out.add(f"{target}.{part.split()[0]}")
    return frozenset(m for m in out if _module_file(m) is not None and _module_file(m) != path)


def dependencies(module: str) -> list[Path]:
    """``module``'s source file and those of every package module it imports, transitively."""
    seen: set[str] = set()
    todo = [module]
    while todo:
        m = todo.pop()
        if m in seen:
            continue
        seen.add(m)
        todo.extend(_imports(m))
    return sorted({_module_file(m) for m in seen if _module_file(m) is not None})


def source_digest(module: str) -> str:
    """sha256 over the sources :func:`dependencies` lists (path and content), with Numba's version."""
    import numba

    h = hashlib.sha256(numba.__version__.encode())
    for p in dependencies(module):
        h.update(p.relative_to(_PKG).as_posix().encode())
        h.update(p.read_bytes())
    return h.hexdigest()


_guarded: set[str] = set()


def _guard(module: str, dispatcher) -> None:
    """Delete ``module``'s cache files if its digest changed since they were written (once per
    module and process, before any of its functions is compiled or loaded)."""
    if module in _guarded:
        return
    _guarded.add(module)
    cache = getattr(dispatcher, "_cache", None)
    path = getattr(cache, "_cache_path", None)
    if path is None:  # no cache for this function (Numba found no writable place)
        return
    stem = Path(sys.modules[module].__file__).stem if module in sys.modules else module.rpartition(".")[2]
    directory = Path(path)
    stamp = directory / f"{stem}.kneedyn-stamp"
    digest = source_digest(module)
    try:
        if stamp.is_file() and stamp.read_text() == digest:
            return
        for f in list(directory.glob(f"{stem}.*.nbi")) + list(directory.glob(f"{stem}.*.nbc")):
            f.unlink(missing_ok=True)
        directory.mkdir(parents=True, exist_ok=True)
        tmp = directory / f".{stem}.kneedyn-stamp.{os.getpid()}.tmp"
        tmp.write_text(digest)
        tmp.replace(stamp)
    except OSError:  # a read-only installation is never edited; Numba's own checks apply
        pass


class _Flags(Flags):
    """Numba's compile flags, with ``values()`` made from a table of the defaults.

    Numba keys its cache of each overloaded function's implementation (every ``x[i]``, ``x[i] = v``
    resolves through ``operator.getitem`` / ``setitem``'s templates, about 27,000 times in the
    first fixed-step compile) by the flags of the compile, and each key's hash and comparison
    rebuilt ``values()`` option by option: 7.7 of the profiled 90 s. The same dictionary, the same
    hash (of the option names) and the same equality, from one dictionary merge."""

    __slots__ = ()

    def values(self):
        return {**_FLAG_DEFAULTS, **self._values}


_FLAG_DEFAULTS = {k: option.default for k, option in _Flags.options.items()}


#: the layout of kneedyn's entries in Numba's cache, part of each kind's name: an entry of an
#: earlier layout is a cache miss (:class:`_StaleCache`). The guard discards kneedyn's own entries
#: when this module changes, but not those of code outside the package that uses these decorators
#: (the tests' kernels, a user's), which an upgraded kneedyn would otherwise misread
_LAYOUT = 3

#: the serialization kind of a :class:`_LinkedLibrary` in the cache (Numba's are "object" and "bitcode")
_LINKED = f"kneedyn-linked-{_LAYOUT}"

#: each cold function's compiled symbol (:data:`jit_cold`, :class:`_ColdLibrary`) -> its module,
#: qualified name, argument types and the digest of its machine code: what a library calling it
#: needs in the execution engine before its own machine code can be linked, and the code it was
#: compiled against (filled as each cold overload compiles or loads)
_COLD_SYMBOLS: dict[str, tuple[str, str, tuple, str]] = {}


class _StaleCache(Exception):
    """A cached library kneedyn cannot use: stored in an earlier layout (:data:`_LAYOUT`), or
    calling a cold function that cannot be loaded, or whose code is no longer the code it was
    compiled against. A cache miss: the function compiles again, and its new code replaces the
    entry."""


def _needs(module) -> tuple[list, list]:
    """What ``module``'s code needs in the process before it can be linked: the cold functions it
    calls (its declarations of their symbols), each symbol with what :func:`_load_needs` loads it
    from; and the slots of the lazy functions it calls (:data:`jit_lazy`), each with the function
    and argument types :func:`_bind` binds it to."""
    names = sorted({fn.name for fn in module.functions if fn.is_declaration and fn.name in _COLD_SYMBOLS})
    slots = sorted({gv.name for gv in module.global_variables if gv.is_declaration and gv.name in _LAZY_SLOTS})
    return [(name, *_COLD_SYMBOLS[name]) for name in names], [(name, *_LAZY_SLOTS[name]) for name in slots]


def _load_needs(needs) -> None:
    """Load (or compile) the cold functions a cached library calls, before its code is linked, and
    give the slots of the lazy functions it calls their addresses (:func:`_slot`; null until
    its first call binds them: :func:`_resolve`).

    The library is stale (:class:`_StaleCache`: a cache miss, compiled again) when a cold callee
    cannot be loaded (its module not importable under the name recorded: a script run as
    ``__main__``, say; or no longer compiling), or when its code is not the code the library was
    compiled against: another symbol (Numba's mangled names carry a counter of the compiling
    process, so a callee compiled again usually has one, and a library naming the old one would
    not link), or the same symbol with other machine code (an edit the guard does not see from
    the caller: a caller outside the package). A lazy callee has no symbol of its own to go stale
    (its slot's name is its argument and return types'), and its code is compiled or loaded only
    when bound; the library is stale when the function is no longer one (moved, say) or is now
    declared with another return type or number of arguments."""
    cold, lazy = needs
    for name, module, qualname, args, digest in cold:
        try:
            dispatcher = _function(module, qualname)
            if not isinstance(dispatcher, _ColdDispatcher):
                raise _StaleCache(name)
            dispatcher.compile(args)  # a compile error: the caller's compile reports it
            cres = dispatcher.overloads[args]
        except Exception:
            raise _StaleCache(name) from None
        if cres.fndesc.mangled_name != name or cres.library.digest != digest:
            raise _StaleCache(name)
    for name, module, qualname, args, returns in lazy:
        try:
            function = _function(module, qualname)
        except Exception:
            raise _StaleCache(name) from None
        if (not isinstance(function, _LazyFunction) or function.returns != returns
                or len(inspect.signature(function.py_func).parameters) != len(args)):
            raise _StaleCache(name)  # moved, or declared otherwise since: compiled again
        _LAZY_SLOTS.setdefault(name, (module, qualname, args, returns))
        _slot(name)


def _function(module: str, qualname: str):
    """The object ``qualname`` names in ``module`` (imported): a function defined in another's body
    is not found."""
    obj = importlib.import_module(module)
    for part in qualname.split("."):
        obj = getattr(obj, part)
    return obj


class _LinkedLibrary(JITCodeLibrary):
    """The code library of a function its compiled callers inline (no wrapper: :data:`jit_inner`),
    which emits no machine code.

    Numba builds each compiled function's library as a whole program: its own IR with that of
    every function it calls linked in, optimized, and emitted as machine code. A caller links the
    callee's optimized IR into its own library and emits it there; nothing ever runs the machine
    code a library without a wrapper emits for itself, which took about 0.1 s for a small
    function and 0.7 s for ``consistent_state``. This library is optimized as Numba's (its
    callers link the same IR), but is never added to the execution engine: no machine code, and
    no symbols to run. The cache keeps its IR as bitcode and loads it as this class again."""

    def _finalize_final_module(self):
        self._finalize_dynamic_globals()
        self._verify_declare_only_symbols()
        # Numba stores each function's environment at its global's address in the engine (the
        # cpython wrapper reads it: these functions have none, so nothing does): a module of
        # those globals alone gives them one
        envs = [gv.name for gv in self._final_module.global_variables
                if gv.name.startswith("_ZN08NumbaEnv") and not gv.is_declaration]
        if envs:
            module = self._codegen._create_empty_module(self.name + ".env")
            for name in envs:
                cpu_target.target_context.declare_env_global(module, name)  # as Numba declares them
            self._codegen._add_module(ll.parse_assembly(str(module)))
            self._codegen._engine.finalize_object()
        self._finalized = True

    def serialize_using_object_code(self):
        return (self.name, _LINKED, (self._final_module.as_bitcode(), _needs(self._final_module)))

    @classmethod
    def loaded(cls, codegen, name, data):
        """The library as the cache stored it (:meth:`serialize_using_object_code`), the cold
        functions it calls loaded first (a caller linking it calls them too)."""
        bitcode, needs = data
        _load_needs(needs)
        library = cls(codegen, name)
        library._final_module = ll.parse_bitcode(bitcode)
        library._finalize_final_module()
        return library


#: the serialization kind of a :class:`_ProgramLibrary` in the cache
_PROGRAM = f"kneedyn-program-{_LAYOUT}"


class _ProgramLibrary(JITCodeLibrary):
    """The code library of a function Python calls (it has a wrapper), whose cached copy parses
    its IR only when a compile links it.

    Numba caches such a library as its machine code and, for callers compiled later that link
    it, its optimized IR as bitcode, which it parses at every load: 48 ms of the 0.13 s a warm
    ``kneedyn run`` spent loading its seven kernels (the stepper's IR is most of its 0.9 MB
    file), for a process that runs them and compiles nothing. The cache here keeps the names of
    the symbols the machine code defines beside them (the execution engine looks a function up
    only by a name it knows) and parses the bitcode the first time a compile asks for it."""

    _shared_bitcode = None

    def serialize_using_object_code(self):
        name, _, (object_code, bitcode) = super().serialize_using_object_code()
        return (name, _PROGRAM, (object_code, bitcode, _defined_symbols(self._get_module_for_linking()),
                                 _needs(self._final_module)))

    @classmethod
    def loaded(cls, codegen, name, data):
        """The library as the cache stored it (:meth:`serialize_using_object_code`), its machine
        code loaded as Numba's own loader does (after the cold functions it calls), its IR left
        unparsed."""
        object_code, bitcode, defined, needs = data
        library = _load_object_code(cls, codegen, name, object_code, defined, needs)
        library._shared_bitcode = bitcode
        return library

    def _get_module_for_linking(self):
        if self._shared_module is None and self._shared_bitcode is not None:
            self._shared_module = ll.parse_bitcode(self._shared_bitcode)
            self._shared_bitcode = None
        return super()._get_module_for_linking()


def _defined_symbols(module) -> list[str]:
    """The names of the functions and globals ``module`` defines."""
    return sorted(gv.name for gvs in (module.functions, module.global_variables) for gv in gvs if not gv.is_declaration)


def _load_object_code(cls, codegen, name, object_code, defined, needs):
    """A library of class ``cls`` holding cached machine code: the cold functions it calls
    loaded first, then its code added to the execution engine as Numba's own loader adds it,
    with the names of the symbols it defines (the engine looks a function up only by a name it
    knows)."""
    _load_needs(needs)
    library = cls(codegen, name)
    library.enable_object_caching()
    library._set_compiled_object(object_code)
    library._finalize_final_module()
    codegen._engine._defined_symbols.update(defined)
    return library


#: the serialization kind of a :class:`_ColdLibrary` in the cache
_COLD = f"kneedyn-cold-{_LAYOUT}"


class _ColdLibrary(JITCodeLibrary):
    """The code library of a cold path's function (:data:`jit_cold`): machine code of its own,
    which its callers call by its symbol instead of linking its IR.

    Numba links every callee's IR into each caller's library, optimizes it there again and emits
    its machine code there again: the contact events' fixed stepper's library held 48,321
    instructions before its module passes, its own function 6,495 of them and the cold functions
    it calls most of the rest (``consistent_state``, ``trial_step``, ``_contact_events``,
    ``_locate``, ``first_event``: 26,715), and each kernel calling them did the same
    (docs/performance.md, "Session 18"). Here each is optimized and emitted once, and the
    execution engine resolves its symbol in each caller's code (:class:`_ColdDispatcher` gives
    callers its symbol without its library). The cache keeps its machine code and the cold
    functions it calls in turn."""

    _digest = None

    def _get_module_for_linking(self):
        raise RuntimeError(f"{self.name} is a cold function's library: its callers call its symbol, never link it")

    @property
    def digest(self) -> str:
        """The SHA-256 of its machine code: what its callers' cache entries were compiled against."""
        if self._digest is None:
            self._ensure_finalized()
            self._digest = hashlib.sha256(self._get_compiled_object()).hexdigest()
        return self._digest

    def serialize_using_object_code(self):
        self._ensure_finalized()
        return (self.name, _COLD, (self._get_compiled_object(), _defined_symbols(self._final_module),
                                   _needs(self._final_module)))

    @classmethod
    def loaded(cls, codegen, name, data):
        """The library as the cache stored it (:meth:`serialize_using_object_code`)."""
        object_code, defined, needs = data
        library = _load_object_code(cls, codegen, name, object_code, defined, needs)
        library._digest = hashlib.sha256(object_code).hexdigest()
        return library


class _CacheImpl(CompileResultCacheImpl):
    """Numba's cache of compile results, which also rebuilds the libraries of kneedyn's own
    kinds (:class:`_LinkedLibrary`, :class:`_ProgramLibrary`, :class:`_ColdLibrary`)."""

    _loaders = {_LINKED: _LinkedLibrary.loaded, _PROGRAM: _ProgramLibrary.loaded, _COLD: _ColdLibrary.loaded}

    def rebuild(self, target_context, payload):
        name, kind, data = payload[0]
        if kind not in self._loaders:
            if str(kind).startswith("kneedyn-"):  # an earlier layout's
                raise _StaleCache(kind)
            return super().rebuild(target_context, payload)
        codegen = target_context.codegen()
        library = self._loaders[kind](codegen, name, data)
        # Numba's rebuild asks the codegen to unserialize the library, which knows only its own
        # kinds: for this call (under Numba's compiler lock) it hands over the one loaded here
        codegen.unserialize_library = lambda serialized: library
        try:
            return super().rebuild(target_context, payload)
        finally:
            del codegen.unserialize_library


#: LLVM's optimization level for kneedyn's compiles (Numba's default is 3): see :class:`_Compiler`
_OPT_LEVEL = numba_config._OptLevel(1)


class _Compiler(Compiler):
    """Numba's compiler with LLVM's loop vectorizer off and its optimization passes at level 1
    (:data:`_OPT_LEVEL`) while it compiles kneedyn's functions.

    The physics works on arrays of a few elements (a 6 x 6 Newton matrix, four ligaments), where
    vectorized loops buy nothing: without them the first fixed compile took 63.6 s against 73.6 s
    and the kernel 6.84 against 7.43 ms (one measurement each, docs/performance.md "Session 14").
    Level 1 instead of Numba's 3, for the function and the module passes, made the first fixed
    compile 20.7 s instead of 24.3 s and the kernel faster, not slower: 3.33-3.58 ms against
    4.51-4.68 ms, three alternated processes each (docs/performance.md "Session 18"; level 2 was
    slower than both). Every result is the same bit for bit: without fastmath LLVM reorders no
    floating-point arithmetic at any level. Numba reads both settings from its configuration at
    each optimization, so they are set for the duration of a compile and restored after it: other
    Numba code in the process keeps its own (except what Numba compiles inside a kneedyn compile,
    its overloads' implementations, which it then reuses). Compiles hold Numba's compiler lock, so no other
    thread compiles meanwhile. (The machine code generator keeps Numba's level, which its target
    machine fixed when it was made.)"""

    def __init__(self, typingctx, targetctx, library, args, return_type, flags, locals):
        super().__init__(typingctx, targetctx, library, args, return_type, _Flags(flags), locals)

    def compile_extra(self, func):
        flags = self.state.flags
        if self.state.library is None:
            wrapped = not (flags.no_cpython_wrapper and flags.no_cfunc_wrapper)
            kind = _ProgramLibrary if wrapped else _LinkedLibrary if flags.forceinline else _ColdLibrary
            library = kind(self.state.targetctx.codegen(), func.__qualname__)
            if kind is not _LinkedLibrary:
                library.enable_object_caching()  # as Numba's lowering does for the library it makes
            self.state.library = library
        return super().compile_extra(func)

    def _compile_core(self):
        saved = numba_config.LOOP_VECTORIZE, numba_config.OPT
        numba_config.LOOP_VECTORIZE = 0
        numba_config.OPT = _OPT_LEVEL
        try:
            return super()._compile_core()
        finally:
            numba_config.LOOP_VECTORIZE, numba_config.OPT = saved


class BorrowedArray(types.Array):
    """The type of an array whose owner keeps it alive for the whole call: Numba counts no
    references of it.

    Its data model is the array's (the same fields and machine layout, so every array operation
    reads it as any array), except that it shows Numba no memory-info to count: binding,
    copying or dropping one, or a tuple of them such as the 32-array ``System``, emits no
    reference-count code at all. With plain array types each copy of the ``System`` into an
    inlined helper and each deletion of one emitted 32 counts: half the stepper's unoptimized
    code and a third of all the kernels' (docs/performance.md, "Session 16"). The arithmetic is
    the same.

    Two things make one: :func:`kneedyn.model.assembly.borrowed_array` (a view with a null
    memory-info), and a call from compiled code to a function only compiled code calls, which
    receives every array borrowed (:class:`_Dispatcher`): the caller holds its arrays until the
    call returns. A slice and a ``copy()`` of one are plain arrays (``Array.copy`` makes the
    plain type), counted as usual; the few operations that hand back the array itself
    (``np.asarray``, a vector's ``.T``, in-place arithmetic) hand back the borrowed one.
    """

    def __init__(self, dtype, ndim, layout, readonly=False, aligned=True):
        plain = types.Array(dtype, ndim, layout, readonly=readonly, aligned=aligned)
        super().__init__(dtype, ndim, layout, readonly=readonly, aligned=aligned, name="borrowed " + plain.name)

    def __repr__(self):
        return "Borrowed" + super().__repr__()

    @classmethod
    def of(cls, t: types.Array) -> BorrowedArray:
        """The borrowed type of array type ``t`` (its dtype, dimensions, layout, mutability)."""
        return cls(t.dtype, t.ndim, t.layout, readonly=not t.mutable, aligned=t.aligned)


class _PassedByPointer:
    """A data model whose value a call passes as one pointer, where Numba passes a structure as
    its fields, one argument each: a ``System`` was 250 arguments, and each call site and callee
    spent an instruction per field to take the value apart and put it together again (a borrowed
    type only, which only kneedyn's compiled functions take: never a Python call's wrapper). The
    callee loads the value at its entry and never writes through the pointer or keeps it.

    To a function LLVM inlines (:func:`_inlined_call`), the pointer is that of the caller's own
    variable, which holds the value: no copy (a copy of a ``System`` or ``Work`` is some 300
    stores, which LLVM removes only after inlining: the events' fixed stepper held 1,700 such
    instructions; docs/performance.md, "Session 19"). To any other function it is a copy in the
    caller's frame: a variable whose address a call that is not inlined receives would stay in
    memory for the whole caller, and the stepper took 5 to 15 % longer so."""

    def get_argument_type(self):
        return self.get_value_type().as_pointer()

    def as_argument(self, builder, value):
        if _INLINED_CALL[0]:
            home = _variable_home(builder, value)
            if home is not None:
                return home
        slot = cgutils.alloca_once(builder, value.type)
        builder.store(value, slot)
        return slot

    def from_argument(self, builder, value):
        return builder.load(value)


#: whether the call kneedyn is lowering is to a function LLVM inlines (:func:`_inlined_call`).
#: Compiles hold Numba's compiler lock: one call at a time
_INLINED_CALL: list[bool] = [False]


def _variable_home(builder, value):
    """The stack slot ``value`` was loaded from (a variable of the function being lowered: Numba
    loads a variable at each use), if the slot still holds it at the call being built: the load
    is in the current block and nothing after it there uses the slot but another load. Else None
    (a copy is passed). A value can be a load made statements before (``y = x`` keeps y as x's
    loaded value), and Numba clears a variable's slot at its last use and stores it again at each
    assignment: passing the slot then would pass what it holds by the call, not the value."""
    if not isinstance(value, llvm_ir.LoadInstr):
        return None
    home = value.operands[0]
    if not (isinstance(home, llvm_ir.AllocaInstr) and home.type.pointee == value.type):
        return None
    for ins in reversed(builder.block.instructions):  # back from the call to the load (a few instructions)
        if ins is value:
            return home
        if not isinstance(ins, llvm_ir.LoadInstr) and any(op is home for op in ins.operands):
            return None
    return None  # loaded in another block


class _ReadOnlyArgument(ArgumentAttributes):
    """LLVM's parameter attributes, with ``readonly`` (which llvmlite does not list)."""

    _known = MappingProxyType({**ArgumentAttributes._known, "readonly": False})


def _inlined_call(fndesc, libs):
    """Numba's lowering of a call to a compiled function (``imputils.user_function``), for one LLVM
    inlines (``forceinline``): its passed-by-pointer arguments are the caller's variables
    (:class:`_PassedByPointer`), and its declaration tells LLVM the callee only reads them and
    keeps no pointer to them (``readonly``, ``captures(none)``), so that the caller's variables
    stay values to LLVM's optimizations before the inlining."""
    numba_call = imputils.user_function(fndesc, libs)

    def call(context, builder, sig, args):
        func = context.declare_function(builder.module, fndesc)
        models = [context.data_model_manager[t] for t in fndesc.argtypes]
        position = 2  # after the return value's and the exception's pointers (Numba's calling convention)
        for model in models:
            count = len(list(_flatten([model.get_argument_type()])))
            if isinstance(model, _PassedByPointer):
                func.args[position].attributes = _ReadOnlyArgument(["captures(none)", "readonly"])
            position += count
        _INLINED_CALL[0] = True
        try:
            return numba_call(context, builder, sig, args)
        finally:
            _INLINED_CALL[0] = False

    call.signature = numba_call.signature
    call.libs = numba_call.libs
    return call


@register_model(BorrowedArray)
class _BorrowedArrayModel(_PassedByPointer, ArrayModel):
    """An array's data model with no member to count references of (:class:`BorrowedArray`)."""

    def traverse(self, builder):
        return []

    def contains_nrt_meminfo(self):
        return False


class BorrowedTuple(types.NamedTuple):
    """The type of a named tuple (a ``System``, a ``Work``, a ``RunState``) whose arrays are
    borrowed (:class:`BorrowedArray`), as a function only compiled code calls receives it.

    Its data model is the tuple's, except that reference counting visits only the members that
    have something to count (none, in kneedyn's tables), where Numba's tuple took each of its
    30 members out of the value at every binding and release, to find nothing; and a call
    passes it by pointer (:class:`_PassedByPointer`)."""

    def __init__(self, types, cls):
        super().__init__(types, cls)
        self.name = "borrowed " + self.name

    @classmethod
    def of(cls, items, instance_class):
        """A borrowed named tuple of ``items`` if they are of more than one type, else Numba's
        named tuple (a homogeneous one is typed as a sequence)."""
        t = types.BaseTuple.from_types(items, instance_class)
        return cls(t.types, instance_class) if isinstance(t, types.NamedTuple) else t


def _has_nrt(t, dmm) -> bool:
    """Whether values of type ``t`` hold memory Numba counts references of (``dmm``: the data
    models)."""
    model = dmm.lookup(t)
    return model.has_nrt_meminfo() or model.contains_nrt_meminfo()


@register_model(BorrowedTuple)
class _BorrowedTupleModel(_PassedByPointer, TupleModel):
    """A named tuple's data model, counting only the members that need it (:class:`BorrowedTuple`)."""

    def _counted(self, t) -> bool:
        return _has_nrt(t, self._dmm)

    def traverse(self, builder):
        return [(t, get) for t, get in super().traverse(builder) if self._counted(t)]

    def contains_nrt_meminfo(self):
        return any(self._counted(t) for t in self._members)


@lower_cast(BorrowedArray, types.Array)
@lower_cast(types.Array, BorrowedArray)
@lower_cast(BorrowedArray, BorrowedArray)
def _same_fields(context, builder, fromty, toty, val):
    """Between borrowed and plain arrays (and a layout or a read-only change): the same fields.
    Where Numba keeps a plain array made from a borrowed one (a binding, an assignment, a
    return) it increfs it, so a borrowed argument's real memory-info stays balanced, and a
    borrowed table's null one makes the counts no-ops."""
    return val


@lower_cast(types.BaseNamedTuple, types.BaseNamedTuple)
def _named_tuple_items(context, builder, fromty, toty, val):
    """A named tuple of arrays as its :func:`call_type` (Numba casts no named tuples itself)."""
    if fromty.instance_class is not toty.instance_class or len(fromty) != len(toty):
        raise NotImplementedError(f"no cast from {fromty} to {toty}")
    if context.get_value_type(fromty) == context.get_value_type(toty):
        return val  # borrowed and plain: the same fields (each item's cast returns it as it is)
    items = [context.cast(builder, builder.extract_value(val, i), f, t) for i, (f, t) in enumerate(zip(fromty, toty))]
    return context.make_tuple(builder, toty, items)


def call_type(t, borrow: bool):
    """``t`` as a kneedyn compiled function receives it from another: each literal as its plain
    type, and each array (at any depth of a tuple) a :class:`BorrowedArray` if ``borrow``, else
    a plain array (the type a call from Python has)."""
    t = types.unliteral(t)
    if isinstance(t, types.Array):
        if isinstance(t, BorrowedArray) == borrow:
            return t
        return BorrowedArray.of(t) if borrow else t.copy()  # Array.copy makes the plain type
    if isinstance(t, (types.StarArgTuple, types.StarArgUniTuple)):  # ``*args``: as Numba folds them
        return t
    if isinstance(t, (types.BaseNamedTuple, types.Tuple, types.UniTuple)):
        items = [call_type(x, borrow) for x in t.types]
        if isinstance(t, types.BaseNamedTuple):
            if borrow:
                return BorrowedTuple.of(items, t.instance_class)
            return types.BaseTuple.from_types(items, t.instance_class)
        return types.BaseTuple.from_types(items)
    return t


def _has_borrowed(t) -> bool:
    """Whether a borrowed array is in ``t`` at any depth (a tuple, an optional, a container):
    the type's name says so, as every type's name spells those of its parts."""
    return "borrowed array(" in str(t)


class _FunctionCache(FunctionCache):
    """Numba's on-disk cache of a function's compiled code, loading it without importing the
    compiler first.

    Numba refreshes its target context before each load, which imports every lowering registry
    (and, through ``numba.np.arraymath``'s BLAS check, ``scipy.linalg``): about 0.45 s of a warm
    ``kneedyn run``, for code that is never compiled in a warm process. A load needs only Numba's
    runtime, initialized as the refresh would, and the hash-secret symbols ``numba.cpython.hashing``
    registers at import; a compile refreshes the context itself (``CompilerBase``)."""

    _impl_class = _CacheImpl

    def load_overload(self, sig, target_context):
        import numba.cpython.hashing  # noqa: F401  (symbols a loaded library may reference)

        rtsys.initialize(target_context)
        with self._guard_against_spurious_io_errors():
            try:
                return self._load_overload(sig, target_context)
            except _StaleCache:  # compiled again
                return None


class _Dispatcher(CPUDispatcher):
    """Numba's dispatcher, except that a call from compiled code compiles the callee for
    :func:`call_type` of its arguments: one specialisation however its callers hold their arrays
    (owned, borrowed, a contiguous view: a strided one keeps its own layout), and no second copy
    for a literal argument (unless the function needs the literal to type).

    A function only compiled code calls (``borrows``) receives its arrays borrowed, and so counts
    no references of them; one that Python calls too receives them plain, the types Python's
    call has, so both calls share one compiled copy (a borrowed type cannot come from Python:
    the wrapper's release of the arguments would count nothing). A borrowing function that would
    return a borrowed argument is refused: the caller's temporary could die under it."""

    borrows = False

    def enable_caching(self):
        self._cache = _FunctionCache(self.py_func)

    def add_overload(self, cres):
        super().add_overload(cres)
        if self.targetoptions.get("forceinline") and not cres.objectmode:  # its callers' calls: _inlined_call
            context = self.targetctx
            context.remove_user_function(cres.entry_point)
            impl = _inlined_call(cres.fndesc, [cres.library])
            context.insert_func_defn([(impl, cres.entry_point, impl.signature)])

    def get_call_template(self, args, kws):
        pysig, args = self._compiler.fold_argument_types(args, kws)
        canonical = tuple(call_type(a, self.borrows) for a in args)
        if self._can_compile:
            try:
                self.compile(canonical)
            except errors.TypingError:
                if canonical == tuple(args) or not any(isinstance(a, types.Literal) for a in args):
                    raise
                # a function that needs a literal argument: the literals as they came, the rest as above
                canonical = tuple(a if isinstance(a, types.Literal) else call_type(a, self.borrows) for a in args)
                self.compile(canonical)
        cres = self.overloads.get(canonical)
        if cres is not None and _has_borrowed(cres.signature.return_type):
            raise errors.TypingError(f"{self.py_func.__qualname__} returns a borrowed array; return a copy")
        # Numba's own template over the arguments as folded here (folding them again would nest
        # a ``*args`` tuple one level deeper)
        name = f"CallTemplate({self.py_func.__name__})"
        template = typing.make_concrete_template(name, key=self.py_func.__name__, signatures=self.nopython_signatures)
        return template, pysig, canonical, {}


class _BorrowingDispatcher(_Dispatcher):
    """:class:`_Dispatcher` of a function only compiled code calls: its arrays come borrowed."""

    borrows = True


class _ColdDispatcher(_BorrowingDispatcher):
    """:class:`_BorrowingDispatcher` of a cold path's function (:data:`jit_cold`), whose callers
    call its symbol: Numba registers each compiled function for its callers with its library,
    which each caller links; this registers it without (:class:`_ColdLibrary`), and records its
    symbol for the caches of its callers (:data:`_COLD_SYMBOLS`)."""

    def add_overload(self, cres):
        super().add_overload(cres)
        context = self.targetctx
        context.remove_user_function(cres.entry_point)
        context.insert_user_function(cres.entry_point, cres.fndesc, ())
        _COLD_SYMBOLS[cres.fndesc.mangled_name] = (self.py_func.__module__, self.py_func.__qualname__,
                                                   tuple(cres.signature.args), cres.library.digest)


#: the prefix of a lazy function's slot (:func:`_slot`), the global its callers' code reads its address from
_SLOT_PREFIX = "kneedyn_lazy_"

#: each lazy function's slot (:data:`jit_lazy`), by name: its module, qualified name, the
#: argument types its callers call it with and the return type they were compiled to expect
#: (filled as each caller compiles or loads)
_LAZY_SLOTS: dict[str, tuple[str, str, tuple, types.Type]] = {}

#: the memory of each slot in this process (a pointer, null until bound)
_SLOT_MEMORY: dict[str, ctypes.c_void_p] = {}


def _slot_name(module: str, qualname: str, args: tuple, returns) -> str:
    """The slot of lazy function ``module.qualname`` for argument types ``args``, called by code
    compiled to expect ``returns``: the same name in every process (Numba's mangled names carry a
    counter of the compiling process), another for a caller compiled against another declaration."""
    key = f"{module}.{qualname}{tuple(str(a) for a in args)} -> {returns}"
    return _SLOT_PREFIX + hashlib.sha256(key.encode()).hexdigest()[:40]


def _slot(name: str) -> ctypes.c_void_p:
    """The memory of slot ``name``, made and given to LLVM's symbol table the first time (a
    caller's code loads the function's address from it)."""
    memory = _SLOT_MEMORY.get(name)
    if memory is None:
        memory = _SLOT_MEMORY[name] = ctypes.c_void_p(0)
        ll.add_symbol(name, ctypes.addressof(memory))
    return memory


def _bind(name: str) -> int:
    """Compile (or load) the lazy function of slot ``name`` for its callers' argument types, check
    that it returns what they were compiled to read, and give the slot its address. A bind that
    failed fails again at once with the same error (a sweep's every run would compile it again)."""
    if name in _BIND_FAILED:  # a new instance each time: one raised again would grow its traceback
        kind, message = _BIND_FAILED[name]
        raise kind(message)
    memory = _slot(name)
    if not memory.value:
        module, qualname, args, returns = _LAZY_SLOTS[name]
        try:
            cold = _function(module, qualname).dispatcher
            cold.compile(args)
            cres = cold.overloads[args]
            if cres.signature.return_type != returns:  # what its callers were compiled to read
                raise TypeError(f"{qualname} is declared to return {returns} but returns "
                                f"{cres.signature.return_type}: correct its jit_lazy declaration")
        except Exception as exc:
            kind = type(exc)
            try:
                kind(str(exc))
            except Exception:  # an error type that needs more than a message
                kind = RuntimeError
            _BIND_FAILED[name] = (kind, str(exc))
            raise
        memory.value = cres.library.get_pointer_to_function(cres.fndesc.mangled_name)
    return memory.value


#: the slots whose bind failed, with the error's type and message (:func:`_bind`)
_BIND_FAILED: dict[str, tuple[type, str]] = {}

#: the error of the last bind that failed inside compiled code on this thread (:func:`_resolve`),
#: for :func:`raise_bind_error` to raise after the call (a thread's call binds on that thread)
_BIND_ERROR = threading.local()


def _resolve(name: bytes) -> int:
    """What a lazy call's code calls when its slot is null (the first call in the process): the
    function bound (:func:`_bind`), its address; 0 after an error, which is kept for
    :func:`raise_bind_error` (a callback from compiled code cannot raise: the call then raises a
    plain RuntimeError). Compiled code calls it through ctypes, which takes the GIL for it (the
    kernels run without)."""
    try:
        return _bind(name.decode())
    except BaseException as exc:  # noqa: BLE001 (kept, and raised after the call)
        _BIND_ERROR.error = exc
        return 0


#: the C-callable :func:`_resolve`, kept alive for the process, and its symbol for compiled code
_RESOLVER = ctypes.CFUNCTYPE(ctypes.c_void_p, ctypes.c_char_p)(_resolve)
_RESOLVE_SYMBOL = "kneedyn_lazy_resolve"
ll.add_symbol(_RESOLVE_SYMBOL, ctypes.cast(_RESOLVER, ctypes.c_void_p).value)


def clear_bind_error() -> None:
    """Forget this thread's failed bind (before a call whose own failure :func:`raise_bind_error`
    is to explain)."""
    _BIND_ERROR.error = None


def raise_bind_error() -> None:
    """Raise the error of the lazy function's bind that failed inside compiled code on this thread
    since :func:`clear_bind_error`, if one did (the call itself raised a RuntimeError saying so): a
    compile error of the function, or a return type other than its declaration."""
    error = getattr(_BIND_ERROR, "error", None)
    if error is not None:
        _BIND_ERROR.error = None
        raise error


class _LazyType(types.Callable, types.Dummy):
    """The Numba type of a :class:`_LazyFunction`: a call types with the declared return type and
    the arguments as a borrowing callee receives them (:func:`call_type`), without compiling the
    function."""

    def __init__(self, lazy):
        self.lazy = lazy
        py_func = lazy.dispatcher.py_func
        super().__init__(name=f"lazy {py_func.__module__}.{py_func.__qualname__}")

    def get_call_type(self, context, args, kws):
        if kws:
            raise errors.TypingError(f"{self.name} takes positional arguments only")
        return typing.signature(self.lazy.returns, *(call_type(a, True) for a in args))

    def get_call_signatures(self):
        return [], True

    def get_impl_key(self, sig):
        return self.lazy


register_model(_LazyType)(OpaqueModel)  # a value of none: as Numba's dispatchers'


class _LazyFunction:
    """A cold path's function (:data:`jit_cold`) that its callers call through a slot, compiled only
    when the first call finds the slot null (:func:`_resolve`), not with them (:data:`jit_lazy`)."""

    def __init__(self, dispatcher, returns):
        if _has_nrt(returns, cpu_target.target_context.data_model_manager):
            raise TypeError(f"{dispatcher.py_func.__qualname__}: a lazy function returns no arrays")
        self.dispatcher = dispatcher
        self.returns = returns
        self.py_func = dispatcher.py_func
        self.numba_type = _LazyType(self)
        self.__doc__ = dispatcher.py_func.__doc__
        self.__qualname__ = dispatcher.py_func.__qualname__
        self.__module__ = dispatcher.py_func.__module__
        lower_builtin(self, types.VarArg(types.Any))(self._lower_call)

    def __call__(self, *args):
        raise TypeError(f"{self.__qualname__} is compiled code's only: Python cannot call it")

    def _lower_call(self, context, builder, sig, args):
        """The call: the address from the slot (bound first if null: :func:`_resolve`; an error if
        that failed), then a call as Numba's own."""
        module, qualname = self.__module__, self.__qualname__
        name = _slot_name(module, qualname, sig.args, sig.return_type)
        _LAZY_SLOTS[name] = (module, qualname, tuple(sig.args), sig.return_type)
        _slot(name)
        gv = builder.module.globals.get(name)
        if gv is None:
            gv = llvm_ir.GlobalVariable(builder.module, llvm_ir.IntType(8).as_pointer(), name)
        with cgutils.if_unlikely(builder, cgutils.is_null(builder, builder.load(gv))):  # the first call: bind it
            resolve = cgutils.get_or_insert_function(
                builder.module, llvm_ir.FunctionType(llvm_ir.IntType(8).as_pointer(), [llvm_ir.IntType(8).as_pointer()]),
                _RESOLVE_SYMBOL)
            builder.call(resolve, [context.insert_const_string(builder.module, name)])
        address = builder.load(gv)
        with cgutils.if_unlikely(builder, cgutils.is_null(builder, address)):
            context.call_conv.return_user_exc(builder, RuntimeError, (f"{qualname} could not be compiled "
                                                                      "(kneedyn._jit.raise_bind_error raises why)",))
        fnty = context.call_conv.get_function_type(sig.return_type, sig.args)
        callee = builder.bitcast(address, fnty.as_pointer())
        status, result = context.call_conv.call_function(builder, callee, sig.return_type, sig.args, args)
        with cgutils.if_unlikely(builder, status.is_error):
            context.call_conv.return_status_propagate(builder, status)
        return result


@typeof_impl.register(_LazyFunction)
def _typeof_lazy(value, c):
    return value.numba_type


def _guarded_njit(borrows: bool, cold: bool = False, **options):
    targetoptions = dict(nopython=True, boundscheck=None, error_model="numpy", nogil=True, **options)
    kind = _ColdDispatcher if cold else _BorrowingDispatcher if borrows else _Dispatcher

    def wrap(func):
        if numba_config.DISABLE_JIT:  # NUMBA_DISABLE_JIT, as njit honours it
            return func
        dispatcher = kind(py_func=func, locals={}, targetoptions=targetoptions, pipeline_class=_Compiler)
        dispatcher.enable_caching()
        _guard(func.__module__, dispatcher)
        return dispatcher

    return wrap


#: the kernels Python calls (a CPython wrapper; compiled callers call them, LLVM may inline). No
#: C wrapper (a ctypes-callable entry, which nothing here uses): the stepper's was 783 of its
#: library's 16,839 instructions (docs/performance.md, "Session 18")
jit = _guarded_njit(borrows=False, no_cfunc_wrapper=True)

#: for the functions only compiled code calls: no CPython or C wrapper (a System's wrapper alone
#: took seconds to compile), and LLVM's ``alwaysinline`` (``forceinline``): LLVM inlines each
#: into its compiled callers, as fast as Numba's IR-level inlining made the hot loop, without
#: its cost (Numba copied the IR and reran its passes at every call site); its library emits no
#: machine code of its own (:class:`_LinkedLibrary`: its callers emit it). Never call one from
#: Python, not even through another function's ``py_func``: with no wrapper, that call crashes
#: (use :data:`jit_inner_py` for such a function)
jit_inner = _guarded_njit(borrows=True, forceinline=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)

#: for the smallest helpers (a few lines, or glue that only loops over calls): inlined at Numba's
#: IR level, so they compile no library of their own (each library costs its LLVM optimization,
#: whole subtree included, however small the function; one with a wrapper its machine code too).
#: Numba copies the IR at every call site, so only small functions used at few sites belong here
jit_ir = _guarded_njit(borrows=False, inline="always")  # inlined before typing: its calls take no call type

#: :data:`jit_inner` with a CPython wrapper, for the few helpers tests and studies also call
jit_inner_py = _guarded_njit(borrows=False, forceinline=True, no_cfunc_wrapper=True)

#: for a cold path's big operation (a consistent state, a trial step): compiled once, with no
#: wrapper, into machine code of its own (:class:`_ColdLibrary`), which every caller calls by its
#: symbol: no kernel links, optimizes and emits a copy of it (docs/performance.md, "Session 18").
#: Its callers cannot inline it, so what a step runs every time belongs in :data:`jit_inner`.
#: Like :data:`jit_inner`, never call one from Python: with no wrapper, that call crashes
jit_cold = _guarded_njit(borrows=True, cold=True, no_cpython_wrapper=True, no_cfunc_wrapper=True)

#: for a cold path's big operation that most runs never take (the contact events' code): compiled
#: like :data:`jit_cold`, but only when a call first reaches it, not with its callers, which call
#: it through a slot holding its address (:class:`_LazyFunction`: a null slot calls back into
#: Python to compile it, :func:`_resolve`). ``returns``: its return type (a Numba type; no
#: arrays), which its callers type the call with before it is compiled (:func:`_bind` checks it).
def jit_lazy(returns):
    def wrap(func):
        dispatcher = jit_cold(func)
        if numba_config.DISABLE_JIT:
            return dispatcher
        return _LazyFunction(dispatcher, returns)

    return wrap
