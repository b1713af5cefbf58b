"""Numba set-up shared by every compiled kernel: kernels compile on first use.

Importing fxtquad compiles nothing. Every kernel is a :class:`Kernel`: its Python
function, one explicit signature and its compile options. It is compiled (or loaded
from numba's on-disk cache) the first time a flight, a metric or a caller needs it,
and :func:`warm` compiles a whole list of them on every core at once (what
``fxtquad reproduce`` and the test suite do before they start). The engine's loop
receives kernels as first-class function values, so one compiled loop serves every
plant/controller/reference combination and is cached on disk once.

Three details matter for speed and for a correct cache:

* Kernels are compiled without numba's reference-counting runtime (NRT) when they
  can be: with it, every call atomically increments and decrements the count of
  each array argument, about a quarter of a simulation step. A kernel that needs the
  runtime (it allocates an array) is compiled with it instead, transparently.
* numba checks a cached function against its own source file only, yet a kernel
  bakes in what it inlines or reads from other modules (helpers such as
  :func:`sincos`, index constants, these options). A kernel's cache is therefore
  stamped with a digest of everything its compilation reads (:func:`dependency_digest`):
  its bytecode and constants, and, recursively, every helper it calls and every global
  value it reads, wherever they are defined. Editing one law recompiles that law, not
  the package.
* A kernel used as a global inside another compiled function (the metric accumulator
  inside the loop, the loop inside the batch) is typed as its compiled dispatcher, so
  it compiles when the caller does.
"""

from __future__ import annotations

import gc
import hashlib
import inspect
import threading
import types as _pytypes
import warnings
from contextlib import contextmanager

import numba
import numpy as np
from numba import njit, types
from numba.core import dispatcher as _nb_dispatcher
from numba.core.caching import FunctionCache
from numba.core.errors import NumbaError, NumbaExperimentalFeatureWarning
from numba.core.extending import _Intrinsic
from numba.extending import typeof_impl

from .lifeline import deferred_interrupts

#: Compilation options for every kernel: cached on disk; IEEE division semantics
#: (x/0 gives inf or nan, which the engine turns into a status, instead of raising).
OPTIONS = {"cache": True, "error_model": "numpy"}


# --- what a compilation reads ----------------------------------------------------
def _code_objects(code):
    yield code
    for c in code.co_consts:
        if isinstance(c, _pytypes.CodeType):
            yield from _code_objects(c)


def _digest_value(v, h, seen, names=()):
    """Feed into ``h`` what a compilation can read of the global value ``v``."""
    if isinstance(v, Kernel):
        v = v.py_func
    elif isinstance(v, _Intrinsic):  # what it generates is its definition's code (and the types it closes over)
        v = v._defn
    elif isinstance(v, _nb_dispatcher.Dispatcher):
        h.update(repr(sorted(v.targetoptions.items(), key=str)).encode())
        v = v.py_func
    if isinstance(v, _pytypes.FunctionType):
        if id(v) in seen:
            h.update(b"<seen>")
            return
        seen.add(id(v))
        if (getattr(v, "__module__", "") or "").split(".")[0] in ("numpy", "math", "numba", "builtins"):
            h.update(f"{v.__module__}.{v.__qualname__}".encode())
            return
        _digest_function(v, h, seen)
    elif isinstance(v, _pytypes.ModuleType):
        h.update(b"module " + v.__name__.encode())
        if v.__name__.split(".")[0] == __name__.split(".")[0]:  # attributes of our own modules it reads
            for n in names:
                if n in vars(v) and not isinstance(vars(v)[n], _pytypes.ModuleType):
                    h.update(n.encode())
                    _digest_value(vars(v)[n], h, seen, names)
    elif isinstance(v, np.ndarray):
        h.update(f"ndarray {v.dtype} {v.shape}".encode())
        h.update(np.ascontiguousarray(v).tobytes())
    elif isinstance(v, (tuple, list)):
        h.update(f"{type(v).__name__} {len(v)}".encode())
        for item in v:
            _digest_value(item, h, seen, names)
    elif isinstance(v, (bool, int, float, complex, str, bytes, type(None))):
        h.update(f"{type(v).__name__} {v!r}".encode())
    elif isinstance(v, type) or callable(v):
        h.update(f"{getattr(v, '__module__', '')}.{getattr(v, '__qualname__', repr(type(v)))}".encode())
    else:
        h.update(f"{type(v).__module__}.{type(v).__qualname__} {v!r}".encode())


def _digest_function(fn, h, seen):
    names = []
    for code in _code_objects(fn.__code__):
        h.update(code.co_code)
        h.update(repr([c for c in code.co_consts if not isinstance(c, _pytypes.CodeType)]).encode())
        h.update(repr(code.co_names).encode())
        names.extend(code.co_names)
    g = fn.__globals__
    for n in sorted(set(names)):
        if n in g:
            h.update(b"global " + n.encode())
            _digest_value(g[n], h, seen, tuple(sorted(set(names))))
    for cell in fn.__closure__ or ():
        _digest_value(cell.cell_contents, h, seen)
    for d in fn.__defaults__ or ():
        _digest_value(d, h, seen)


def dependency_digest(fn, sig=None, options=None) -> str:
    """A digest of everything the compilation of ``fn`` reads (see the module docstring).

    Parameters
    ----------
    fn : function
        The Python function a kernel compiles.
    sig : numba signature, optional
    options : dict, optional
        Compile options.
    """
    h = hashlib.sha256()
    h.update(f"numba {numba.__version__} numpy {np.__version__}".encode())
    h.update(repr(sig).encode() + repr(sorted((options or {}).items())).encode())
    _digest_function(fn, h, set())
    return h.hexdigest()


class _DependencyCache(FunctionCache):
    """numba's on-disk cache, stale when anything the compilation reads changes (not the file's other lines)."""

    stamp = None  # set on the class made for each kernel

    def __init__(self, py_func):
        super().__init__(py_func)
        self._cache_file._source_stamp = self.stamp


# --- kernels compiled on first use --------------------------------------------------
_REGISTRY: list = []  # every Kernel created, in creation order (what warm() compiles by default)
_LOCK = threading.RLock()


@contextmanager
def _cache_lock(disp):
    """Hold an exclusive lock on ``disp``'s entry in the disk cache (a ``.lock`` file beside its index).

    Processes that need the same kernel at once (the reproduction's sections, a fork_map's
    workers, the background compilation) compile it once: the first compiles and writes the
    cache, the others wait for the lock and then load what it wrote. Without a usable cache
    directory (read-only, numba internals moved) nothing is locked.
    """
    import os

    fd = None
    try:
        import fcntl

        cf = disp._cache._cache_file
        os.makedirs(cf._cache_path, exist_ok=True)
        fd = os.open(os.path.join(cf._cache_path, cf._index_name + ".lock"), os.O_RDWR | os.O_CREAT, 0o644)
        fcntl.flock(fd, fcntl.LOCK_EX)
    except Exception:  # pragma: no cover - no lock: at worst two processes compile the same kernel
        if fd is not None:
            os.close(fd)
        fd = None
    if fd is not None:
        _HELD.add(fd)
    try:
        yield
    finally:
        if fd is not None:
            _HELD.discard(fd)
            os.close(fd)  # releases the lock


_HELD: set = set()  # the lock files this process holds open


def _forget_held_locks() -> None:
    # a forked child shares its parent's locks through the descriptors it inherits: close them,
    # or a child that asks for a kernel its parent is compiling would wait on a lock it holds itself
    import os

    for fd in _HELD:
        try:
            os.close(fd)
        except OSError:
            pass
    _HELD.clear()


try:
    import os as _os

    _os.register_at_fork(after_in_child=_forget_held_locks)
except AttributeError:  # pragma: no cover - not POSIX
    pass


class Kernel:
    """A numba kernel with one explicit signature, compiled on first use.

    Calling it calls the compiled code; :attr:`dispatcher` is the numba dispatcher (what a
    compiled caller taking a first-class function receives); :attr:`py_func` is the
    Python twin. Pass kernels to compiled code through :func:`compiled`.

    Parameters
    ----------
    fn : function
        The kernel's Python source (numba's subset).
    sig : numba signature
    options : dict
        numba options; ``nrt_fallback`` retries with the runtime when compiling without
        it fails.
    """

    def __init__(self, fn, sig, options: dict, nrt_fallback: bool = False):
        self.py_func = fn
        self.signature = sig
        self.options = dict(options)
        self.nrt_fallback = nrt_fallback
        self._dispatcher = None
        self.__name__ = fn.__name__
        self.__qualname__ = fn.__qualname__
        self.__module__ = fn.__module__
        self.__doc__ = fn.__doc__
        self.__wrapped__ = fn
        _REGISTRY.append(self)

    def __repr__(self):
        state = "compiled" if self._dispatcher is not None else "not compiled yet"
        return f"<fxtquad kernel {self.__module__}.{self.__qualname__} ({state})>"

    @property
    def is_compiled(self) -> bool:
        """Whether this process holds the compiled code already."""
        return self._dispatcher is not None

    @property
    def dispatcher(self):
        """The compiled numba dispatcher (compiled, or loaded from the disk cache, now if need be).

        While kernels compile in the background (:func:`warm_async`), a kernel among them is
        waited for (first in the queue) and then loaded from the disk cache, not compiled twice.
        """
        d = self._dispatcher
        if d is None:
            bg = _BACKGROUND
            if bg is not None:
                bg.wait(self)
            with _LOCK:
                if self._dispatcher is None:
                    self._dispatcher = self._compile()
                d = self._dispatcher
        return d

    def _make(self, options):
        opts = {k: v for k, v in options.items() if k != "cache"}
        disp = njit(cache=True, **opts)(self.py_func)
        stamp = dependency_digest(self.py_func, self.signature, opts)
        try:
            disp._cache = type("_KernelCache", (_DependencyCache,), {"stamp": stamp})(disp.py_func)
        except Exception:  # pragma: no cover - numba internals moved: plain numba caching
            pass
        return disp

    def _compile(self):
        attempts = [self.options]
        if self.nrt_fallback:
            attempts.append({k: v for k, v in self.options.items() if k != "_nrt"})
        for i, opts in enumerate(attempts):
            disp = self._make(opts)
            try:
                # a Ctrl-C waits for the compilation: raised inside LLVM's callback into Python, ctypes would print it;
                # another process compiling the same kernel is waited for, then its result loaded from the disk cache
                with _cache_lock(disp), warnings.catch_warnings(), deferred_interrupts():
                    warnings.simplefilter("ignore", NumbaExperimentalFeatureWarning)  # function arguments
                    disp.compile(self.signature)
                    if not getattr(getattr(disp, "stats", None), "cache_hits", True):
                        # a real compilation leaves LLVM modules whose finalizers call into LLVM: collect
                        # them here, while Ctrl-C waits, not at a later collection that a Ctrl-C could
                        # interrupt inside a finalizer ('Exception ignored in ObjectRef.__del__', CI)
                        gc.collect()
            except NumbaError:
                if i + 1 == len(attempts):
                    raise
                continue
            disp.disable_compile()
            return disp
        raise AssertionError("unreachable")  # pragma: no cover

    def in_disk_cache(self) -> bool:
        """Whether the compiled code is in numba's disk cache (so that using it costs no compilation)."""
        if self._dispatcher is not None:
            return True
        for opts in [self.options] + ([{k: v for k, v in self.options.items() if k != "_nrt"}]
                                      if self.nrt_fallback else []):
            disp = self._make(opts)
            try:
                if disp._cache.load_overload(self.signature, disp.targetctx) is not None:
                    return True
            except Exception:  # an unreadable cache entry: it will be compiled
                return False
        return False

    def _walk(self):
        """The functions this kernel's compilation reads (itself, its helpers), and the kernels it calls."""
        seen, funcs, kernels, todo = set(), [], [], [self.py_func]
        while todo:
            fn = todo.pop()
            if id(fn) in seen or not isinstance(fn, _pytypes.FunctionType):
                continue
            seen.add(id(fn))
            funcs.append(fn)
            for code in _code_objects(fn.__code__):
                for n in code.co_names:
                    v = fn.__globals__.get(n)
                    if isinstance(v, Kernel):
                        kernels.append(v)
                        todo.append(v.py_func)
                    elif isinstance(v, _nb_dispatcher.Dispatcher):
                        todo.append(v.py_func)
        return funcs, kernels

    def cost(self) -> int:
        """A rough compile cost: the bytecode size of the kernel and everything it inlines or calls."""
        return sum(len(c.co_code) for fn in self._walk()[0] for c in _code_objects(fn.__code__))

    def calls(self) -> list:
        """The other kernels this one calls (compiled with it), directly or not."""
        return list(dict.fromkeys(self._walk()[1]))

    def __call__(self, *args):
        return self.dispatcher(*(a.dispatcher if isinstance(a, Kernel) else a for a in args))

    def __reduce__(self):
        return (_kernel_by_name, (self.__module__, self.__qualname__))


def _kernel_by_name(module: str, qualname: str):
    import importlib

    obj = importlib.import_module(module)
    for part in qualname.split("."):
        obj = getattr(obj, part)
    return obj


@typeof_impl.register(Kernel)
def _typeof_kernel(val, c):
    # a kernel read as a global of compiled code is its compiled dispatcher
    return types.Dispatcher(val.dispatcher)


def compiled(obj):
    """The compiled dispatcher of a :class:`Kernel`; anything else unchanged (a Python callable)."""
    return obj.dispatcher if isinstance(obj, Kernel) else obj


def kernel(fn, sig, **options) -> Kernel:
    """A :class:`Kernel` of ``fn`` with signature ``sig`` and numba ``options`` (cached on disk)."""
    return Kernel(fn, sig, {**options, "cache": True})


def all_kernels() -> list:
    """Every kernel defined so far (in the modules imported so far), in definition order."""
    return list(_REGISTRY)


def _warm_one(k):
    k.dispatcher  # noqa: B018 - compiles (or loads) and writes the disk cache
    return None


def _package_kernels() -> list:
    import_all_kernels()
    return [k for k in all_kernels() if k.__module__.startswith(__name__.rsplit(".", 1)[0] + ".")]


_COMPILER_READY = False


def _one(x):
    return x + 1.0


def ready_compiler() -> None:
    """Initialise numba's compiler in this process now, once (about 0.4 CPU s), before forking workers.

    numba builds its typing and target contexts on the first compilation or cache load of a
    process. A process forked after that inherits them; one forked before builds its own: each
    section of the reproduction, each compile worker and each flight worker paid it again.
    """
    global _COMPILER_READY
    if not _COMPILER_READY:
        njit(types.float64(types.float64))(_one)
        _COMPILER_READY = True


class _Background:
    """Kernels compiling in forked workers, into the disk cache, each once.

    A kernel is compiled after the kernels it calls (then loaded from the disk cache, not
    compiled again inside its caller's job), in the order of ``first`` and then largest first;
    one job per worker at a time, so that a kernel this process asks for (:meth:`wait`) can be
    put at the head of the queue.
    """

    def __init__(self, jobs, workers: int, first=(), on_done=None):
        import multiprocessing
        import os

        from .lifeline import child_init  # Ctrl-C is the caller's; workers die with it

        self._cond = threading.Condition()
        self._pending = {id(k): k for k in jobs}
        self._deps = {id(k): {id(c) for c in k.calls() if id(c) in self._pending} for k in jobs}
        rank: dict = {}
        for k in first:  # what a kernel calls is compiled before it
            for j in (*(id(c) for c in k.calls()), id(k)):
                rank.setdefault(j, len(rank))
        self._pid = os.getpid()
        self._prio = {id(k): (rank.get(id(k), len(rank)), -k.cost()) for k in jobs}
        self._running: set = set()
        self._urgent = 0
        self._on_done = on_done
        self.workers = max(1, min(workers, len(jobs)))
        ready_compiler()  # in the workers, inherited: this process loads what they compile anyway
        self._pool = multiprocessing.get_context("fork").Pool(self.workers, initializer=child_init,
                                                              initargs=(os.getpid(),))
        with self._cond:
            self._fill()

    def _fill(self) -> None:  # with the condition held
        while len(self._running) < self.workers:
            ready = [i for i in self._pending if i not in self._running and not self._deps[i] & self._pending.keys()]
            if not ready:
                return
            i = min(ready, key=self._prio.__getitem__)
            self._running.add(i)
            # a worker finds the kernel by its place in the registry it inherited (a kernel pickles by
            # its name, and some are bound to another name than their function's)
            self._pool.apply_async(_warm_registered, (_REGISTRY.index(self._pending[i]),), callback=lambda _, i=i: self._done(i),
                                   error_callback=lambda _, i=i: self._done(i))

    def _done(self, i) -> None:
        # a job that failed is simply not in the cache: this process compiles it when it needs
        # it, and raises the compiler's error there
        with self._cond:
            self._running.discard(i)
            self._pending.pop(i, None)
            self._fill()
            self._cond.notify_all()
        if self._on_done is not None:
            self._on_done()

    def _hurry(self, i) -> None:  # with the condition held: i and what it calls to the head of the queue
        self._urgent -= 1
        for j in (i, *self._deps[i]):
            if j in self._pending:
                self._prio[j] = (self._urgent, 0)

    def wait(self, k) -> None:
        """Return once ``k`` is compiled into the disk cache (at once if it is not a job here)."""
        import os

        if os.getpid() != self._pid:  # a forked child of this process (fork_map): it compiles or loads alone
            return
        with self._cond:
            if id(k) not in self._pending:
                return
            self._hurry(id(k))
            self._fill()
            while id(k) in self._pending:
                self._cond.wait()

    @property
    def owned(self) -> bool:
        """Whether this process started the compilation (not a forked child of it)."""
        import os

        return os.getpid() == self._pid

    def has(self, k) -> bool:
        """Whether ``k`` is a job not finished yet."""
        with self._cond:
            return id(k) in self._pending

    @property
    def remaining(self) -> int:
        """Jobs not finished yet."""
        with self._cond:
            return len(self._pending)

    def join(self) -> None:
        """Wait for every job, then end the workers."""
        with self._cond:
            while self._pending:
                self._cond.wait()
        self._pool.close()
        self._pool.join()

    def stop(self) -> None:
        """End the workers now (jobs not finished are compiled here when needed)."""
        self._pool.terminate()
        self._pool.join()
        with self._cond:
            self._pending.clear()
            self._cond.notify_all()


_BACKGROUND: _Background | None = None


def _warm_registered(i: int):
    return _warm_one(_REGISTRY[i])


def compile_jobs(kernels=None) -> tuple[list, list]:
    """What :func:`warm` would do: ``(todo, jobs)``, the kernels not loaded here yet and, among
    them, those to compile (not in the disk cache), largest first, without the ones another
    job compiles as its callee."""
    if kernels is None:
        kernels = _package_kernels()
    todo = [k for k in dict.fromkeys(kernels) if not k.is_compiled]
    missing = [k for k in todo if not k.in_disk_cache()]
    # a kernel that another missing one calls is compiled by that one's job (not twice, in two workers)
    called = {id(c) for k in missing for c in k.calls()}
    jobs = sorted((k for k in missing if id(k) not in called), key=lambda k: -k.cost())
    return todo, jobs


def warm(kernels=None, workers: int | None = None, progress=None) -> int:
    """Compile kernels on every core (into the disk cache), then load them here.

    Parameters
    ----------
    kernels : iterable of Kernel, optional
        Default: every kernel of the package (:func:`all_kernels` after importing the
        block packages).
    workers : int, optional
        Processes (default: the cores this process may use); compilation is spread by
        :func:`fxtquad._parallel.fork_map`, largest kernels first.
    progress : object with ``task(label, total)``, optional
        A progress reporter (:mod:`fxtquad.experiments.progress`); one step per compile job.

    Returns
    -------
    int
        How many compile jobs ran (0: everything came from the disk cache).
    """
    from contextlib import nullcontext

    todo, missing = _missing(kernels)
    if _BACKGROUND is not None and _BACKGROUND.owned:  # compiling already (warm_async): wait for those
        missing = [k for k in missing if not _BACKGROUND.has(k)]
    if len(missing) > 1 and _can_fork():
        bar = progress.task("Compiling kernels (once per install)", len(missing)) if progress else nullcontext(None)
        with bar as step:
            bg = _Background(missing, workers or _cores(), on_done=step)
            try:
                bg.join()
            except BaseException:
                bg.stop()
                raise
    for k in todo:
        k.dispatcher  # noqa: B018 - from the disk cache now (or compiled here: one job, or no fork)
    return len(missing)


def _missing(kernels) -> tuple[list, list]:
    """The kernels among ``kernels`` (default: the package's) not loaded here yet, and among them those
    not in the disk cache."""
    if kernels is None:
        kernels = _package_kernels()
    todo = [k for k in dict.fromkeys(kernels) if not k.is_compiled]
    return todo, [k for k in todo if not k.in_disk_cache()]


def _cores() -> int:
    from ._parallel import cores

    return cores()


def _can_fork() -> bool:
    import multiprocessing

    return "fork" in multiprocessing.get_all_start_methods() and not multiprocessing.current_process().daemon


def warm_async(kernels=None, first=(), workers: int | None = None):
    """Start compiling kernels on every core (into the disk cache) and return at once.

    This process goes on meanwhile (reads, builds, flies what is compiled already); a kernel
    it needs that is still queued is compiled next and waited for (:attr:`Kernel.dispatcher`).

    Parameters
    ----------
    kernels : iterable of Kernel, optional
        Default: every kernel of the package.
    first : sequence of Kernel
        Compiled first, in this order (those needed first); the others largest first.
    workers : int, optional
        Processes (default: the cores this process may use).

    Returns
    -------
    object or None
        The background compilation (``join()`` waits for it and ends its workers; ``remaining``
        counts its jobs not finished), or None when nothing is missing or workers cannot be forked.
    """
    global _BACKGROUND
    if _BACKGROUND is not None:
        return None
    _, missing = _missing(kernels)
    if not missing or not _can_fork():
        return None
    _BACKGROUND = _Background(missing, workers or _cores(), first=first)
    return _BACKGROUND


def end_async(bg, wait: bool = True) -> None:
    """End a :func:`warm_async` compilation (nothing if ``bg`` is None): wait for its jobs, or
    (``wait=False``, the caller is failing) stop its workers at once."""
    global _BACKGROUND
    if bg is None:
        return
    try:
        bg.join() if wait else bg.stop()
    except BaseException:
        bg.stop()
        raise
    finally:
        if _BACKGROUND is bg:
            _BACKGROUND = None


def warm_missing(kernels) -> None:
    """:func:`warm` the kernels among ``kernels`` not compiled here yet, if any (cheap when all are).

    A flight's first run compiles its kernels and the engine's loop on every core this way.
    """
    pending = [k for k in kernels if isinstance(k, Kernel) and not k.is_compiled]
    if pending:
        warm(pending)


def import_all_kernels() -> None:
    """Import every module of the package that defines kernels (so that :func:`all_kernels` lists them all)."""
    import importlib

    for mod in ("plant", "actuators", "environment", "sensors", "control", "reference", "simulation.engine",
                "simulation.batch", "metrics", "experiments.timing"):
        importlib.import_module(f"{__name__.rsplit('.', 1)[0]}.{mod}")


def _jit_kernel(fn, sig):
    return Kernel(fn, sig, {**OPTIONS, "_nrt": False}, nrt_fallback=True)


f8 = types.float64
i8 = types.int64
vec = types.float64[::1]

# Block signatures (the flight is wired from blocks of these kinds; see simulation/engine.py).
#: Plant right-hand side ``rhs(t, x, uin, p, dx)``: x the plant state, uin the plant input
#: (:data:`fxtquad.plant.quadrotor.PLANT_INPUT_SIZE` entries), p params, dx out.
PLANT_SIG = types.void(f8, vec, vec, vec, vec)
#: Plant output map ``out(x, p, y)``: the eq. 7 state y (12,) the controller and sensors see.
OUTPUT_SIG = types.void(vec, vec, vec)
#: Plant projection ``proj(x, p)`` after each step (e.g. renormalising a quaternion), in place.
PROJECT_SIG = types.void(vec, vec)
#: Plant measurement ``meas(x, dx, p, m)``: the plant's extra measured outputs m (e.g. an
#: accelerometer's specific force) from its state x and state derivative dx.
MEASURE_SIG = types.void(vec, vec, vec, vec)
#: Actuator ``act(t, xa, cmd, p, uin, dxa, sig)``: from its continuous state xa and the
#: held command cmd (4,), writes the applied inputs uin[0:4], dxa and its logged signals sig.
ACTUATOR_SIG = types.void(f8, vec, vec, vec, vec, vec, vec)
#: Discrete block ``blk(k, t, y, p, s, out)`` advanced once per step k (environment, sensor):
#: reads y, updates its own state s in place, writes its output out.
DISCRETE_SIG = types.void(i8, f8, vec, vec, vec, vec)
#: Controller ``ctrl(t, x, xc, r, g, u, dxc, aux)``; u (4,), dxc like xc, aux out.
CONTROLLER_SIG = types.void(f8, vec, vec, vec, vec, vec, vec, vec)
#: Reference ``ref(t, p, r)``; r (18,) out, layout in :mod:`fxtquad.reference.base`.
REFERENCE_SIG = types.void(f8, vec, vec)

PLANT_FN = types.FunctionType(PLANT_SIG)
OUTPUT_FN = types.FunctionType(OUTPUT_SIG)
PROJECT_FN = types.FunctionType(PROJECT_SIG)
MEASURE_FN = types.FunctionType(MEASURE_SIG)
ACTUATOR_FN = types.FunctionType(ACTUATOR_SIG)
DISCRETE_FN = types.FunctionType(DISCRETE_SIG)
CONTROLLER_FN = types.FunctionType(CONTROLLER_SIG)
REFERENCE_FN = types.FunctionType(REFERENCE_SIG)


def jit_plant(fn):
    """A plant right-hand side with the plant signature."""
    return _jit_kernel(fn, PLANT_SIG)


def jit_output(fn):
    """A plant output map with the output signature."""
    return _jit_kernel(fn, OUTPUT_SIG)


def jit_project(fn):
    """A plant projection with the projection signature."""
    return _jit_kernel(fn, PROJECT_SIG)


def jit_measure(fn):
    """A plant measurement map with the measurement signature."""
    return _jit_kernel(fn, MEASURE_SIG)


def jit_actuator(fn):
    """An actuator kernel with the actuator signature."""
    return _jit_kernel(fn, ACTUATOR_SIG)


def jit_discrete(fn):
    """A discrete block (environment, sensor) with the discrete signature."""
    return _jit_kernel(fn, DISCRETE_SIG)


def jit_controller(fn):
    """A controller kernel with the controller signature."""
    return _jit_kernel(fn, CONTROLLER_SIG)


def jit_reference(fn):
    """A reference kernel with the reference signature."""
    return _jit_kernel(fn, REFERENCE_SIG)


def jit_helper(fn):
    """An inlinable scalar helper (no fixed signature; compiled inside the kernels that call it)."""
    return njit(inline="always", **OPTIONS)(fn)


def jit_function(fn):
    """A helper compiled on its own and called, not copied into its callers by numba (no fixed signature).

    For a large helper called at several places or by several kernels (a channel of a law, a
    whole law, an observer's update). numba's inlining (:func:`jit_helper`) copies a helper's
    intermediate code into every call site, and the helpers it inlines into each copy: the
    fixed-time laws, whose channels are called six times and inline three terms each, took
    10-21 CPU s to compile each. Compiled once per argument types in a process and linked into
    each caller (where LLVM still inlines it when it is worth it), the same law compiles in
    about 3 s, with the same arithmetic (no fast-math: inlining moves no rounding). Not cached
    on disk by itself: a kernel's cache holds the code of the functions it calls, stamped with
    their sources (:func:`dependency_digest`); numba's own cache of a helper would be checked
    against its file only.
    """
    return njit(**{k: v for k, v in OPTIONS.items() if k != "cache"})(fn)


def pure_python(fn, _done=None):
    """A copy of ``fn`` that runs uncompiled all the way down.

    A kernel's ``py_func`` still calls its helpers compiled (they are numba dispatchers
    among its globals). Here every kernel or dispatcher ``fn`` reads as a global is
    replaced, recursively, by its own uncompiled copy: the whole law in the interpreter
    (what "pure Python" timings measure). Same numbers as the compiled law up to the last
    bit (CPython's ``x ** n`` calls ``pow``).
    """
    done = {} if _done is None else _done
    fn = getattr(fn, "py_func", fn)
    if id(fn) in done:
        return done[id(fn)]
    names = {n for code in _code_objects(fn.__code__) for n in code.co_names}
    glb = dict(fn.__globals__)
    copy = _pytypes.FunctionType(fn.__code__, glb, fn.__name__, fn.__defaults__, fn.__closure__)
    done[id(fn)] = copy
    for n in names:
        v = glb.get(n)
        if isinstance(v, (Kernel, _nb_dispatcher.Dispatcher)):
            glb[n] = pure_python(v.py_func, done)
    return copy


@njit(inline="always", **OPTIONS)
def clip(v, lo, hi):
    """``v`` clipped to ``[lo, hi]`` (``lo`` below, ``hi`` above; NaN passes through)."""
    if v < lo:
        return lo
    if v > hi:
        return hi
    return v


# --- a fused sine/cosine ------------------------------------------------------
# The plant needs sin and cos of the same three angles at every RK4 stage; libm's
# separate calls are about half the cost of a simulation step. This is fdlibm's
# kernel (Cody-Waite reduction by pi/2, degree-13/14 minimax polynomials, error
# below 1 ulp for |x| < 1e5 rad); larger arguments fall back to libm.
import math as _math

_PIO2_1 = 1.57079632673412561417e00
_PIO2_1T = 6.07710050650619224932e-11
_INV_PIO2 = 6.36619772367581382433e-01
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11


@njit(inline="always", **OPTIONS)
def sincos(x):
    """``(sin(x), cos(x))`` in one pass, within 1 ulp of libm for |x| < 1e5 rad."""
    if abs(x) < 0.78:
        # below pi/4 the reduction gives n = 0 and r = x exactly: skipping it changes
        # no bit and shortens the dependency chain (attitude angles are mostly here)
        r = x
        q = 0
    elif abs(x) < 1e5:
        n = _math.floor(x * _INV_PIO2 + 0.5)
        r = (x - n * _PIO2_1) - n * _PIO2_1T
        q = int(n) & 3
    else:
        return _math.sin(x), _math.cos(x)
    z = r * r
    s = r + r * z * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
    hz = 0.5 * z
    w = 1.0 - hz
    c = w + (((1.0 - w) - hz) + z * z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6))))))
    if q == 0:
        return s, c
    if q == 1:
        return c, -s
    if q == 2:
        return -s, -c
    return -c, s


# --- a fast two-argument arctangent ---------------------------------------------
# The rigid body's output map needs three atan2 per step (its ZYX Euler angles);
# libm's calls are most of that map's cost. This is fdlibm's atan (s_atan.c: reduction
# to |x| < 7/16 about 0.5, 1, 1.5 and infinity, hi/lo parts of atan at those points,
# an 11-term odd polynomial; error below 1 ulp), with atan2's quadrant logic; x = 0 and
# non-finite cases fall back to libm. Within 1 ulp of libm (tested).
_ATAN_HI = (4.63647609000806093515e-01, 7.85398163397448278999e-01, 9.82793723247329054082e-01,
            1.57079632679489655800e+00)
_ATAN_LO = (2.26987774529616870924e-17, 3.06161699786838301793e-17, 1.39033110312309984516e-17,
            6.12323399573676603587e-17)
_AT0, _AT1, _AT2, _AT3 = 3.33333333333329318027e-01, -1.99999999998764832476e-01, 1.42857142725034663711e-01, \
    -1.11111104054623557880e-01
_AT4, _AT5, _AT6, _AT7 = 9.09088713343650656196e-02, -7.69187620504482999495e-02, 6.66107313738753120669e-02, \
    -5.83357013379057348645e-02
_AT8, _AT9, _AT10 = 4.97687799461593236017e-02, -3.65315727442169155270e-02, 1.62858201153657823623e-02
_PI_HI = 3.1415926535897931160e+00
_PI_LO = 1.2246467991473531772e-16
_H0, _H1, _H2, _H3 = _ATAN_HI
_L0, _L1, _L2, _L3 = _ATAN_LO


@njit(inline="always", **OPTIONS)
def _atan_nonneg(x):
    """fdlibm's atan for x >= 0 (or +inf, nan)."""
    if x < 0.4375:
        z = x * x
        w = z * z
        s1 = z * (_AT0 + w * (_AT2 + w * (_AT4 + w * (_AT6 + w * (_AT8 + w * _AT10)))))
        s2 = w * (_AT1 + w * (_AT3 + w * (_AT5 + w * (_AT7 + w * _AT9))))
        return x - x * (s1 + s2)
    if x < 1.1875:
        if x < 0.6875:
            hi, lo = _H0, _L0
            x = (2.0 * x - 1.0) / (2.0 + x)
        else:
            hi, lo = _H1, _L1
            x = (x - 1.0) / (x + 1.0)
    elif x < 2.4375:
        hi, lo = _H2, _L2
        x = (x - 1.5) / (1.0 + 1.5 * x)
    else:
        hi, lo = _H3, _L3
        x = -1.0 / x
    z = x * x
    w = z * z
    s1 = z * (_AT0 + w * (_AT2 + w * (_AT4 + w * (_AT6 + w * (_AT8 + w * _AT10)))))
    s2 = w * (_AT1 + w * (_AT3 + w * (_AT5 + w * (_AT7 + w * _AT9))))
    return hi - ((x * (s1 + s2) - lo) - x)


@njit(inline="always", **OPTIONS)
def atan2(y, x):
    """``atan2(y, x)`` [rad] in ``[-pi, pi]``, within 1 ulp of libm (signed zeros as libm)."""
    if x > 0.0:
        a = _atan_nonneg(abs(y) / x)
    elif x < 0.0:
        a = _PI_HI - (_atan_nonneg(abs(y) / -x) - _PI_LO)
    else:
        return _math.atan2(y, x)
    return _math.copysign(a, y)
