"""The tests' fork server for the command line: ``python -m nfexp.cli ...`` without Python's start-up.

A test that runs the CLI as a user does (a subprocess: its exit code, its output, its files) pays
~1.5 s of CPU per process before the command does anything: Python, numpy, numba, pandas, pyarrow,
typer, pydantic, the cached kernels (and matplotlib's pyplot for a figure: 0.5-1 s more).  :func:`run` and :func:`Popen` (shaped like :mod:`subprocess`'s)
instead ask a server (one per pytest worker, started on first use, gone when the worker ends) that
has imported all that once and starts no thread; per command it forks a child that

* starts its own session (``os.setsid``, as ``start_new_session=True``: ``os.killpg(p.pid, ...)``
  reaches it and only it), goes to ``cwd``, takes ``env`` as its whole environment, has the caller's
  stdin/stdout/stderr (sent over a Unix socket with ``socket.send_fds``) as its fds 0/1/2 and new
  ``sys.stdin/stdout/stderr`` on them (buffered as Python buffers them: by ``isatty``);
* runs what ``python -m nfexp.cli`` runs (``runpy.run_module(..., run_name="__main__")``) and ends as
  Python ends: ``SystemExit``'s code, an uncaught exception's traceback and exit 1, the non-daemon
  threads joined, the atexit functions, the final flush (a failing stdout: 120), ``os._exit``.

The caller gets the child's pid at once and its exit status when it ends (``-N``: killed by signal N).

A real subprocess runs instead (the same call of :mod:`subprocess`) when ``NFEXP_TEST_FORK=0``; when
the argv is not ``sys.executable -m nfexp.cli ...``; when an argument subprocess has that this
does not (``preexec_fn``, ``pass_fds``, ``user``, ``shell``, ...); when ``env`` changes what is read
at start-up (:data:`STARTUP_VARS`: numba's, Python's, ``NFEXP_JIT`` -- the one ``NFEXP_*`` read at
import, nfexp/jit.py --, the locale, the loader, the BLAS/OpenMP threads) or where ``nfexp`` would be
imported from (``cwd`` and ``PYTHONPATH`` must lead to this tree first, ``cwd`` holding no Python
module of its own); or when the server cannot start.  Tests of the start-up itself (test_startup.py:
imports, ``sys.modules``, the first compile) use :mod:`subprocess` directly.

What still differs from a fresh process, so a test must not rely on it through this module: the
modules the server loaded are in ``sys.modules`` (and in the memory a child maps: a memory cap wants a
real subprocess, as test_hostile's does); the child's parent is a monitor fork of the server, not
the test; numpy's global random state is the server's (nfexp seeds its own generators).  Asked
anew in each child: the git commit of the provenance, the temporary folder, every warning.
"""
from __future__ import annotations

import io
import json
import locale
import os
import re
import selectors
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MODULES = ("nfexp.cli",)                 # what `python -m X` may name

#: environment variables a fresh interpreter (or a module it imports) reads at start-up: a request whose
#: ``env`` differs from the server's in one of them runs as a real subprocess
STARTUP_VARS = re.compile(r"^(NUMBA_|PYTHON|NFEXP_JIT$|LC_|LANG$|LANGUAGE$|LD_|OMP_|MKL_|OPENBLAS_|ARROW_|"
                          r"MPL|TZ$|TMPDIR$|HOME$|CONDA|VIRTUAL_ENV$)")

#: keyword arguments of subprocess.Popen this serves (the others, e.g. preexec_fn, mean a real subprocess)
_SERVED = {"cwd", "env", "stdin", "stdout", "stderr", "text", "universal_newlines", "encoding", "errors",
           "start_new_session", "close_fds", "bufsize"}


# ----------------------------------------------------------------------------- the client

class _Server:
    """The worker's server: its process, its socket's path, the environment it started with."""

    def __init__(self):
        self.dir = tempfile.mkdtemp(prefix="nfexp-fork-")
        self.path = os.path.join(self.dir, "s")
        self.env = _base_env()
        self.proc = subprocess.Popen([sys.executable, __file__, self.path], cwd=ROOT, env=self.env,
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                     start_new_session=True)
        line = self.proc.stdout.readline()         # after its imports and the kernels' warm-up
        if line.strip() != b"ready":
            self.proc.kill()
            self.proc.wait()
            self.close()
            raise OSError(f"the fork server did not start ({line!r})")

    def close(self):
        try:
            self.proc.stdin.close()                # its lifeline: the server ends when it reads EOF
            self.proc.wait(10)
        except Exception:
            self.proc.kill()
        for p in (self.path, self.dir):
            try:
                os.unlink(p) if p == self.path else os.rmdir(p)
            except OSError:
                pass


def _base_env() -> dict:
    """The environment a server starts with: this process's, this tree first on PYTHONPATH."""
    pp = os.environ.get("PYTHONPATH", "")
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), *([pp] if pp else [])])}


_SERVER: _Server | None | bool = None        # None: not started yet; False: cannot be used
_LOCK = threading.Lock()


def _server() -> _Server | None:
    global _SERVER
    with _LOCK:
        if _SERVER is None:
            try:
                _SERVER = _Server()
                import atexit

                atexit.register(_SERVER.close)
            except Exception:
                _SERVER = False
        return _SERVER or None


def enabled() -> bool:
    return os.environ.get("NFEXP_TEST_FORK", "1") != "0"


def _module_of(argv) -> str | None:
    """``X`` when ``argv`` is ``[sys.executable, "-m", X, ...]`` with X one of :data:`MODULES`."""
    argv = [str(a) for a in argv] if isinstance(argv, (list, tuple)) else None
    if not argv or len(argv) < 3 or argv[1] != "-m" or argv[2] not in MODULES:
        return None
    if os.path.realpath(argv[0]) != os.path.realpath(sys.executable) and argv[0] != sys.executable:
        return None
    return argv[2]


def _nfexp_root(cwd: str, env: dict) -> str | None:
    """The folder a fresh ``python -m`` in ``cwd`` with ``env`` imports nfexp from (cwd, then PYTHONPATH)."""
    for p in [cwd, *[q for q in env.get("PYTHONPATH", "").split(os.pathsep) if q]]:
        p = os.path.join(cwd, p)
        if os.path.exists(os.path.join(p, "nfexp", "__init__.py")):
            return os.path.realpath(p)
    return None


def servable(args, cwd=None, env=None, **kw) -> bool:
    """Whether the fork server runs this call as a fresh process would (module doc: when it does not)."""
    if not enabled() or _module_of(args) is None or set(kw) - _SERVED:
        return False
    if kw.get("bufsize", -1) not in (-1, 0, 1) or kw.get("close_fds", True) is not True:
        return False
    cwd = os.path.realpath(cwd if cwd is not None else os.getcwd())
    env = dict(os.environ if env is None else env)
    base = _SERVER.env if _SERVER else _base_env()      # what the server has (or will have) read at start-up
    for k in {*env, *base}:
        if STARTUP_VARS.match(k) and k != "PYTHONPATH" and env.get(k) != base.get(k):
            return False
    if _nfexp_root(cwd, env) != os.path.realpath(ROOT):
        return False
    rest = lambda e: [os.path.realpath(os.path.join(cwd, q)) for q in e.get("PYTHONPATH", "").split(os.pathsep)  # noqa: E731
                      if q and os.path.realpath(os.path.join(cwd, q)) != os.path.realpath(ROOT)]
    if rest(env) != rest(base):
        return False
    if cwd != os.path.realpath(ROOT):         # a module of the working folder would shadow an imported one
        try:
            if any(e.name.endswith(".py") or os.path.exists(os.path.join(e.path, "__init__.py"))
                   for e in os.scandir(cwd)):
                return False
        except OSError:
            return False
    return True


class ForkPopen:
    """A CLI child of the fork server, used as a :class:`subprocess.Popen` is."""

    def __init__(self, args, *, cwd=None, env=None, stdin=None, stdout=None, stderr=None, text=None,
                 universal_newlines=None, encoding=None, errors=None, bufsize=-1, start_new_session=True,
                 close_fds=True):
        self.args, self.returncode = args, None
        self.text_mode = bool(text or universal_newlines or encoding or errors)
        self._enc = encoding or locale.getpreferredencoding(False)
        self._err = errors or "strict"
        server = _server()
        if server is None:
            raise OSError("no fork server")
        mine, theirs, self.stdin, self.stdout, self.stderr = [], [], None, None, None

        def end(spec, fd, reading):          # the child's fd for spec, and our end of a pipe
            if spec is None:
                return fd, None
            if spec == subprocess.PIPE:
                r, w = os.pipe()
                mine.append(w if reading else r)
                theirs.append(r if reading else w)
                return (r if reading else w), (w if reading else r)
            if spec == subprocess.DEVNULL:
                d = os.open(os.devnull, os.O_RDWR)
                theirs.append(d)
                return d, None
            return (spec if isinstance(spec, int) else spec.fileno()), None

        fd0, w0 = end(stdin, 0, True)
        fd1, r1 = end(stdout, 1, False)
        fd2, r2 = (fd1, None) if stderr == subprocess.STDOUT else end(stderr, 2, False)
        self.stdin = self._wrap(w0, "w", bufsize) if w0 is not None else None
        self.stdout = self._wrap(r1, "r", bufsize) if r1 is not None else None
        self.stderr = self._wrap(r2, "r", bufsize) if r2 is not None else None
        req = {"module": _module_of(args), "argv": [str(a) for a in args[3:]],
               "cwd": os.path.realpath(cwd if cwd is not None else os.getcwd()),
               "env": dict(os.environ if env is None else env)}
        self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        try:
            self._sock.connect(server.path)
            socket.send_fds(self._sock, [json.dumps(req).encode()], [fd0, fd1, fd2])
            msg = self._sock.recv(64)
        finally:
            for fd in theirs:
                os.close(fd)
        if not msg.startswith(b"pid "):
            raise OSError(f"the fork server did not start the command ({msg!r})")
        self.pid = int(msg.split()[1])

    def _wrap(self, fd, mode, bufsize):
        if not self.text_mode:
            return io.open(fd, mode + "b", buffering=bufsize)
        if mode == "w":
            return io.TextIOWrapper(io.open(fd, "wb", buffering=bufsize), encoding=self._enc, errors=self._err,
                                    write_through=True, line_buffering=bufsize == 1)
        return io.TextIOWrapper(io.open(fd, "rb"), encoding=self._enc, errors=self._err)

    # -- status
    def _status(self, timeout) -> bool:
        if self.returncode is not None:
            return True
        if timeout is not None:
            sel = selectors.DefaultSelector()
            sel.register(self._sock, selectors.EVENT_READ)
            ready = sel.select(timeout)
            sel.close()
            if not ready:
                return False
        msg = self._sock.recv(64)
        if not msg.startswith(b"exit "):         # the server or its monitor is gone: as killed
            self.returncode = -signal.SIGKILL
        else:
            self.returncode = os.waitstatus_to_exitcode(int(msg.split()[1]))
        self._sock.close()
        return True

    def poll(self):
        self._status(0)
        return self.returncode

    def wait(self, timeout=None):
        if not self._status(timeout):
            raise subprocess.TimeoutExpired(self.args, timeout)
        return self.returncode

    def send_signal(self, sig):
        if self.poll() is None:
            try:
                os.kill(self.pid, sig)
            except ProcessLookupError:
                pass

    def terminate(self):
        self.send_signal(signal.SIGTERM)

    def kill(self):
        self.send_signal(signal.SIGKILL)

    def _kill_group(self):
        if self.poll() is None:
            try:
                os.killpg(self.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
        self.wait()

    def communicate(self, input=None, timeout=None):
        """As :meth:`subprocess.Popen.communicate`: feeds ``input``, reads stdout and stderr to their end
        (threads, as subprocess on Windows), then waits; TimeoutExpired leaves the child running."""
        if not hasattr(self, "_readers"):
            self._out = {}

            def read(name, f):
                self._out[name] = f.read()
                f.close()

            self._readers = [threading.Thread(target=read, args=(n, f), daemon=True)
                             for n, f in (("stdout", self.stdout), ("stderr", self.stderr)) if f is not None]
            for t in self._readers:
                t.start()
            if self.stdin is not None:
                try:
                    if input:
                        self.stdin.write(input)
                    self.stdin.close()
                except BrokenPipeError:
                    pass
        deadline = None if timeout is None else time.monotonic() + timeout
        for t in self._readers:
            t.join(None if deadline is None else max(0.0, deadline - time.monotonic()))
            if t.is_alive():
                raise subprocess.TimeoutExpired(self.args, timeout)
        self.wait(None if deadline is None else max(0.0, deadline - time.monotonic()))
        return self._out.get("stdout"), self._out.get("stderr")

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        for f in (self.stdout, self.stderr, self.stdin):
            if f is not None:
                try:
                    f.close()
                except OSError:
                    pass
        self.wait()


def Popen(args, **kw):
    """:class:`ForkPopen` when :func:`servable`, else :class:`subprocess.Popen` (the same arguments)."""
    if servable(args, **kw):
        try:
            return ForkPopen(args, **kw)
        except OSError:
            pass
    return subprocess.Popen(args, **kw)


def run(args, *, input=None, capture_output=False, timeout=None, check=False, **kw):
    """:func:`subprocess.run`, through the fork server when :func:`servable` (on a timeout the child's
    whole group is killed before TimeoutExpired is raised)."""
    if not servable(args, **kw):
        return subprocess.run(args, input=input, capture_output=capture_output, timeout=timeout, check=check, **kw)
    if capture_output:
        kw["stdout"] = kw["stderr"] = subprocess.PIPE
    if input is not None:
        kw["stdin"] = subprocess.PIPE
    try:
        p = ForkPopen(args, **kw)
    except OSError:
        return subprocess.run(args, input=input, timeout=timeout, check=check, **kw)
    try:
        out, err = p.communicate(input, timeout)
    except subprocess.TimeoutExpired:
        p._kill_group()
        raise
    if check and p.returncode:
        raise subprocess.CalledProcessError(p.returncode, args, out, err)
    return subprocess.CompletedProcess(args, p.returncode, out, err)


def run_line(line: str, *, cwd, env, timeout):
    """A shell line ``nfexp ARGS [> FILE]`` (words as the shell splits them) as :func:`run` with the
    output captured as text (``> FILE``: stdout to that file, relative to ``cwd``); None when the line
    holds anything else a shell would do (the caller runs it in a shell)."""
    import shlex

    special = _shell_specials(line)
    if special - {">"} or line.count(">") > 1:
        return None
    words, target = shlex.split(line), None
    if special:                                       # `... > FILE`, the last two words
        if len(words) < 3 or words[-2] != ">":
            return None
        target, words = words[-1], words[:-2]
    if not words or words[0] != "nfexp":
        return None
    args = [sys.executable, "-m", "nfexp.cli", *words[1:]]
    if not servable(args, cwd=cwd, env=env):
        return None
    if target is None:
        return run(args, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    with open(os.path.join(cwd, target), "w") as f:
        p = run(args, cwd=cwd, env=env, stdout=f, stderr=subprocess.PIPE, text=True, timeout=timeout)
    p.stdout = ""                                     # as the shell's captured stdout: all went to the file
    return p


def _shell_specials(line: str) -> set[str]:
    """The characters a shell would act on in ``line``: outside quotes, and ``$ ` \\`` within double
    quotes (so that only plain words, quoted or not, and one ``>`` are run without a shell)."""
    out, quote = set(), None
    for ch in line:
        if quote == "'":
            quote = None if ch == "'" else quote
        elif quote == '"':
            if ch in '$`\\':
                out.add(ch)
            quote = None if ch == '"' else quote
        elif ch in "'\"":
            quote = ch
        elif ch in "|&;<>()$`\\*?[]{}~#!\n\t":
            out.add(ch)
    return out | ({"unclosed"} if quote else set())


# ----------------------------------------------------------------------------- the server

def _load() -> None:
    """What the commands import, and the kernels loaded (tests/warm_kernels.py), in the server."""
    import nfexp.cli  # noqa: F401
    from nfexp.studies.worker import preload
    from nfexp.runs import provenance

    real = provenance.git_commit
    provenance.git_commit = lambda: None            # asked by each child anew (the tree may change)
    try:
        preload()
    finally:
        provenance.git_commit = real
    import warm_kernels

    warm_kernels.warm()
    for m in ("nfexp.review", "nfexp.studies.cli", "nfexp.fmu.cli", "nfexp.fmu.export", "scipy.integrate", "scipy.signal",
              "pydantic", "yaml"):
        try:
            __import__(m)
        except Exception:
            pass
    try:            # pyplot on the Agg backend, as nfexp's figures load it (0.5-1 s a process), and mathtext's grammar
        from matplotlib.mathtext import MathTextParser

        from nfexp.review.figures import _plt

        _plt()
        MathTextParser("agg").parse(r"$\lambda_d$")
    except Exception:
        pass


def _child(req: dict, fds: list[int], conn: socket.socket, ready: int) -> None:
    """The command's process (never returns): a fresh interpreter's state as far as the command sees."""
    code = 0
    try:
        os.setsid()
        os.write(ready, b"1")
        os.close(ready)
        conn.close()
        for i, fd in enumerate(fds):
            os.dup2(fd, i, inheritable=True)
        for fd in set(fds) - {0, 1, 2}:
            os.close(fd)
        os.chdir(req["cwd"])
        os.environ.clear()
        os.environ.update(req["env"])
        sys.path[0] = req["cwd"]
        tempfile.tempdir = None
        import warnings

        warnings._filters_mutated()                 # a warning the server's warm-up showed is shown again
        warnings.onceregistry.clear()
        from nfexp.runs import provenance

        provenance.git_commit.cache_clear()
        enc, errs = sys.__stdout__.encoding, sys.__stdout__.errors      # as Python chose them for the server
        tty = os.isatty(1)
        sys.stdin = sys.__stdin__ = io.TextIOWrapper(io.open(0, "rb", closefd=False), encoding=enc, errors=errs)
        sys.stdout = sys.__stdout__ = io.TextIOWrapper(io.open(1, "wb", closefd=False), encoding=enc, errors=errs,
                                                       line_buffering=tty)
        sys.stderr = sys.__stderr__ = io.TextIOWrapper(io.open(2, "wb", closefd=False), encoding=enc,
                                                       errors="backslashreplace", line_buffering=True)
        sys.argv = ["-m", *req["argv"]]
    except BaseException:
        os._exit(126)
    killed_by = None
    try:
        import runpy

        sys.modules.pop(req["module"], None)        # as in a fresh `python -m`: only its __main__ copy runs
        pkg, _, name = req["module"].rpartition(".")
        if pkg and hasattr(sys.modules.get(pkg), name):
            delattr(sys.modules[pkg], name)
        runpy.run_module(req["module"], run_name="__main__", alter_sys=True)
    except SystemExit as ex:
        code = _exit_code(ex.code)
    except KeyboardInterrupt:
        sys.excepthook(*sys.exc_info())
        killed_by = signal.SIGINT                   # as Python: it ends killed by the SIGINT
    except BaseException:
        sys.excepthook(*sys.exc_info())
        code = 1
    try:
        threading._shutdown()                       # the non-daemon threads joined, as at Python's exit
    except BaseException:
        pass
    import atexit

    atexit._run_exitfuncs()
    try:
        sys.stdout.flush()
    except BaseException as ex:                     # Python: "Exception ignored ..." and 120
        print(f"Exception ignored on flushing sys.stdout:\n{type(ex).__name__}: {ex}", file=sys.stderr)
        code = code or 120
    try:
        sys.stderr.flush()
    except BaseException:
        pass
    if killed_by is not None:
        signal.signal(killed_by, signal.SIG_DFL)
        os.kill(os.getpid(), killed_by)
    os._exit(code & 0xFF)


def _exit_code(code) -> int:
    if code is None:
        return 0
    if isinstance(code, int):
        return code
    try:
        print(code, file=sys.stderr)
    except BaseException:
        pass
    return 1


def _monitor(conn: socket.socket) -> None:
    """A fork of the server per request: starts the command, says its pid, waits, says its status."""
    code = 0
    try:
        msg, fds, _, _ = socket.recv_fds(conn, 1 << 22, 3)
        req = json.loads(msg)
        r, w = os.pipe()
        pid = os.fork()
        if pid == 0:
            os.close(r)
            _child(req, fds, conn, w)
        os.close(w)
        for fd in fds:
            os.close(fd)
        os.read(r, 1)                           # the child leads its own session now (or is gone)
        os.close(r)
        conn.send(f"pid {pid}".encode())
        _, status = os.waitpid(pid, 0)
        conn.send(f"exit {status}".encode())
    except BaseException:
        code = 1
    os._exit(code)


def serve(path: str) -> None:
    """The server's loop: one monitor forked per connection; ends when stdin (its lifeline) closes."""
    sys.path[0] = str(ROOT)                   # not tests/: a child sees the path a fresh `python -m` has
    sys.path.insert(1, str(Path(__file__).parent))
    _load()
    sys.path.remove(str(Path(__file__).parent))
    sys.modules.pop("warm_kernels", None)
    if threading.active_count() != 1:     # (native pools -- OpenBLAS's, jemalloc's -- have their fork handlers)
        print(f"threads: {threading.enumerate()}", flush=True)
        return
    lst = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    lst.bind(path)
    lst.listen(64)
    sys.stdout.write("ready\n")
    sys.stdout.flush()
    sel = selectors.DefaultSelector()
    sel.register(lst, selectors.EVENT_READ)
    sel.register(sys.stdin, selectors.EVENT_READ)
    while True:
        for key, _ in sel.select(1.0):
            if key.fileobj is sys.stdin:
                if not os.read(0, 4096):
                    return
                continue
            conn, _ = lst.accept()
            if os.fork() == 0:
                sel.close()
                lst.close()
                _monitor(conn)
            conn.close()
        try:
            while os.waitpid(-1, os.WNOHANG)[0]:
                pass
        except ChildProcessError:
            pass


if __name__ == "__main__":
    serve(sys.argv[1])
