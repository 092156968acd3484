"""The models' numba kernels, runnable as compiled code or as the same source in plain Python.

Every kernel of ``models/`` is decorated with :func:`kernel` instead of ``numba.njit(cache=True)``.  In the
default mode (``numba``) that *is* ``njit(cache=True)``: the first call compiles (or loads numba's on-disk
cache) and every later call is machine code, as campaigns, benchmarks and the test suite need.

A short-lived command on a fresh install would spend 7-34 s compiling before its first result, so the first-use
commands (``vsbench solve``, ``vsbench sim``) call :func:`first_use` before they import a model:

- the robot's kernels are cached (a *ready stamp* written by the background compiler, below, and keyed on the
  Python version, numba's install and the size and mtime of every file under ``models/``): compiled mode, as today;
- otherwise: *python* mode - the kernels stay the plain functions (numba is not even imported) - and a detached
  low-priority process compiles every robot's kernels into numba's cache (this robot first) and writes one
  ready stamp per robot.  A long-running process (the simulator) watches for its robot's stamp and then
  switches to the compiled kernels (:func:`use_compiled`) while it runs.

Switching rebinds, in every loaded ``models.*`` module, each global that holds a kernel (the module that
defines it and every module that imported it by name) to the plain function or its numba dispatcher; all
kernels switch together, because a compiled kernel may only call compiled kernels.  Both modes run the same
source, so they give the same solutions to rounding (``tests/models/test_jit_modes.py``).

``VSBENCH_JIT=numba`` makes :func:`first_use` always compile in-process (today's behaviour; the test suite
sets it; an unknown value counts as ``numba``), ``VSBENCH_JIT=python`` always interpreted;
``VSBENCH_JIT_BACKGROUND=0`` starts no background compiler.  The stamps and the compiler's lock file live where
numba writes its cache: ``NUMBA_CACHE_DIR`` if set, else ``models/__pycache__``.  Only the robots' statics
kernels take part: the commands a campaign, a benchmark or ``vsbench run`` use never call :func:`first_use` and
compile in-process as before.

    python -c "from models import jit; jit.compile_main(['pam'])"    # what the background process runs
"""
from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import threading
from pathlib import Path

MODE_ENV = "VSBENCH_JIT"
BACKGROUND_ENV = "VSBENCH_JIT_BACKGROUND"
ROBOTS = ("rod-driven", "twin-pivot", "tendon", "pam", "erem")   # registry names, the compile order
_ALIASES = {"tendon-cosserat": "tendon", "pam-cosserat": "pam"}
STAMP_POLL_S = 1.0          # how often a long-running process looks for its ready stamp
BACKGROUND_NICE = 19        # the background compiler only takes CPU nobody else wants

_MODELS_DIR = Path(__file__).resolve().parent


class _Kernel:
    """One decorated function: its plain Python form and (once made) its numba dispatcher."""

    def __init__(self, py_func) -> None:
        self.py_func = py_func
        self.dispatcher = None

    def compiled(self):
        if self.dispatcher is None:
            import numba

            self.dispatcher = numba.njit(cache=True)(self.py_func)
        return self.dispatcher


_kernels: list[_Kernel] = []
_mode: str | None = None    # "numba" | "python"; None: not chosen yet (decorating then gives "numba")
_lock = threading.RLock()
_watcher: threading.Thread | None = None


def _env_mode() -> str:
    value = os.environ.get(MODE_ENV, "auto").strip().lower() or "auto"
    return value if value in ("auto", "numba", "python") else "numba"   # anything else: today's behaviour


def mode() -> str:
    """The kernels' current form: ``"numba"`` (compiled) or ``"python"`` (interpreted)."""
    if _mode is not None:
        return _mode
    return "python" if _env_mode() == "python" else "numba"


def kernel(fn):
    """Decorator of a models kernel: ``numba.njit(cache=True)`` in numba mode, ``fn`` itself in python mode."""
    k = _Kernel(fn)
    with _lock:
        _kernels.append(k)
        return fn if mode() == "python" else k.compiled()


def _rebind(to_compiled: bool) -> None:
    swap = {}
    for k in _kernels:
        if to_compiled:
            swap[id(k.py_func)] = k.compiled()
        elif k.dispatcher is not None:
            swap[id(k.dispatcher)] = k.py_func
    if not swap:
        return
    for name, module in list(sys.modules.items()):
        if module is None or not (name == "models" or name.startswith("models.")):
            continue
        namespace = vars(module)
        for attr, value in list(namespace.items()):
            new = swap.get(id(value))
            if new is not None:
                namespace[attr] = new


def use_compiled() -> None:
    """Compiled kernels from now on (numba imported; each kernel loads its cache or compiles on first call)."""
    global _mode
    with _lock:
        if mode() != "numba":
            _rebind(True)
        _mode = "numba"


def use_python() -> None:
    """Interpreted kernels from now on (the same source as plain Python functions)."""
    global _mode
    with _lock:
        if mode() != "python":
            _rebind(False)
        _mode = "python"


def robot_name(name: str) -> str:
    """The registry name of robot ``name`` (``tendon-cosserat`` -> ``tendon``); ValueError if unknown."""
    name = _ALIASES.get(name, name)
    if name not in ROBOTS:
        raise ValueError(f"unknown robot {name!r}; known: {', '.join(ROBOTS)}")
    return name


def cache_dir() -> Path:
    """Where numba writes the models' cache and where the ready stamps go."""
    env = os.environ.get("NUMBA_CACHE_DIR")
    return Path(env) if env else _MODELS_DIR / "__pycache__"


def fingerprint() -> str:
    """A key that changes when numba's cache of the models could be stale: the Python version, where numba is
    installed and when (its ``__init__.py``), the size and mtime of every ``models/**.py``.  Cheap: numba is
    located, not imported."""
    from importlib.util import find_spec

    h = hashlib.sha1()
    h.update(sys.version.encode())
    spec = find_spec("numba")
    if spec is not None and spec.origin:
        st = os.stat(spec.origin)
        h.update(f"{spec.origin}:{st.st_size}:{st.st_mtime_ns};".encode())
    for path in sorted(_MODELS_DIR.rglob("*.py")):
        st = path.stat()
        h.update(f"{path.relative_to(_MODELS_DIR)}:{st.st_size}:{st.st_mtime_ns};".encode())
    return h.hexdigest()[:16]


def stamp_path(robot: str, key: str | None = None) -> Path:
    return cache_dir() / f"vsbench-jit-{robot_name(robot)}-{key or fingerprint()}.ready"


def lock_path(key: str | None = None) -> Path:
    return cache_dir() / f"vsbench-jit-{key or fingerprint()}.lock"


def is_ready(robot: str, key: str | None = None) -> bool:
    """True when the background compiler has cached every kernel ``robot``'s solves use."""
    return stamp_path(robot, key).exists()


def _writable(directory: Path) -> bool:
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    return os.access(directory, os.W_OK)


def process_alive(pid: int) -> bool:
    """Whether process ``pid`` runs; a zombie (exited, not yet reaped by anyone) counts as gone."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(") ")[-1][0] != "Z"
    except OSError:   # no /proc: the signal's answer stands
        return True


def compiler_pid(key: str | None = None) -> int | None:
    """The pid of the background compiler working on this cache, or None."""
    try:
        pid = int(lock_path(key).read_text().strip() or 0)
    except (OSError, ValueError):
        return None
    return pid if pid > 0 and process_alive(pid) else None


def start_background_compile(first: str, key: str | None = None) -> subprocess.Popen | None:
    """Start the detached low-priority compiler (robot ``first`` first, then the rest) unless one is running."""
    if compiler_pid(key) is not None:
        return None
    order = [robot_name(first)] + [r for r in ROBOTS if r != robot_name(first)]
    code = f"from models import jit; jit.compile_main({order!r})"
    return subprocess.Popen([sys.executable, "-c", code], cwd=str(_MODELS_DIR.parent), stdin=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
                            close_fds=True)


def first_use(robot: str, long_running: bool = False) -> str:
    """Choose the kernels' form for a command that solves ``robot`` once (or, ``long_running``, for a while);
    call it before the robot's model is imported.  Returns the mode chosen (``"numba"`` or ``"python"``)."""
    env = _env_mode()
    if env == "numba":
        use_compiled()
        return "numba"
    if env == "python":
        use_python()
        return "python"
    if _ALIASES.get(robot, robot) not in ROBOTS:
        use_compiled()      # a robot without kernels of its own here: nothing to choose
        return "numba"
    key = fingerprint()
    if is_ready(robot, key) or not _writable(cache_dir()):
        use_compiled()      # cached (or nowhere to put a stamp: compile in-process, as numba alone would)
        return "numba"
    use_python()
    if os.environ.get(BACKGROUND_ENV, "1") != "0":
        start_background_compile(robot, key)
    if long_running:
        _watch_for_stamp(robot, key)
    return "python"


def _watch_for_stamp(robot: str, key: str) -> None:
    """A daemon thread that switches this process to the compiled kernels once ``robot``'s stamp exists."""
    global _watcher
    stop = threading.Event()

    def watch() -> None:
        while not stop.wait(STAMP_POLL_S):
            if mode() != "python":
                return
            if is_ready(robot, key):
                use_compiled()
                return

    with _lock:
        if _watcher is None or not _watcher.is_alive():
            _watcher = threading.Thread(target=watch, name="vsbench-jit-watch", daemon=True)
            _watcher.start()


def _take_lock(path: Path) -> bool:
    for _ in range(2):
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            try:
                pid = int(path.read_text().strip() or 0)
            except (OSError, ValueError):
                pid = 0
            if pid and process_alive(pid):
                return False
            try:
                path.unlink()           # a compiler that died left it
            except FileNotFoundError:
                pass
            continue
        with os.fdopen(fd, "w") as f:
            f.write(str(os.getpid()))
        return True
    return False


def compile_main(robots: list[str]) -> int:
    """The background compiler: compile (or load) each robot's kernels with numba by warm-up solves
    (:mod:`models.jit_warmup`), then write that robot's ready stamp.  One compiler per cache at a time."""
    try:
        os.nice(BACKGROUND_NICE)
    except (OSError, AttributeError):   # AttributeError: no os.nice on this platform
        pass
    key = fingerprint()
    directory = cache_dir()
    directory.mkdir(parents=True, exist_ok=True)
    lock = lock_path(key)
    if not _take_lock(lock):
        return 0
    try:
        use_compiled()
        from models import jit_warmup

        for robot in robots:
            jit_warmup.warm_up(robot_name(robot))
            tmp = directory / f".{stamp_path(robot, key).name}.{os.getpid()}"
            tmp.write_text("ready\n")
            os.replace(tmp, stamp_path(robot, key))
    finally:
        try:
            lock.unlink()
        except FileNotFoundError:
            pass
    return 0
