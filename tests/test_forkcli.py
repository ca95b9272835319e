"""The tests' fork server (tests/_forkcli.py) against a real subprocess: the same exit code, stdout and
stderr; signals, groups, timeouts, the environment and the folder a child has; the fallback."""
import os
import signal
import subprocess
import sys
import time

import pytest

import _forkcli as fork
from conftest import EXPERIMENTS, ROOT

CLI = [sys.executable, "-m", "nfexp.cli"]


@pytest.fixture(scope="module")
def server():
    if not fork.enabled():
        pytest.skip("NFEXP_TEST_FORK=0: the fork server is off")
    s = fork._server()
    assert s is not None, "the fork server did not start"
    return s


def _both(args, tmp_path, **kw):
    real = subprocess.run([*CLI, *map(str, args)], cwd=tmp_path, capture_output=True, text=True, timeout=120, **kw)
    forked = fork.ForkPopen([*CLI, *map(str, args)], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, **kw)
    out, err = forked.communicate(timeout=120)
    return real, (forked.returncode, out, err)


@pytest.mark.parametrize("case", ["good", "bad", "version"])
def test_the_fork_gives_what_a_fresh_process_gives(server, tmp_path, case):
    """`nfexp validate` of a good and of a bad file (exit 2, the located lines), `nfexp --version`."""
    env = dict(server.env)
    (tmp_path / "bad.yaml").write_text("simulation:\n  t_end: -1\nplant: {m1: nope}\n")
    args = {"good": ["validate", EXPERIMENTS / "headline.yaml"], "bad": ["validate", "bad.yaml"],
            "version": ["--version"]}[case]
    real, (code, out, err) = _both(args, tmp_path, env=env)
    assert (code, out, err) == (real.returncode, real.stdout, real.stderr)
    assert code == {"good": 0, "bad": 2, "version": 0}[case]
    if case == "bad":
        assert len(err.splitlines()) == 2 and "bad.yaml:2: simulation.t_end = -1" in err, err


def _popen(server, args, **kw):
    p = fork.Popen([*CLI, *args], env=server.env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)
    assert isinstance(p, fork.ForkPopen)
    return p


def _alive(pid) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as f:       # a zombie is not alive
        return f.read().split(")")[-1].split()[0] != "Z"


def test_sigkill_gives_minus_9_and_killpg_reaches_the_group(server, tmp_path):
    """A child is the leader of its own session (os.killpg of its pid reaches it): SIGKILL -> -9."""
    p = _popen(server, ["run", str(EXPERIMENTS / "headline.yaml"), "--out", str(tmp_path), "-q",
                        "--set", "simulation.t_end=3000"], cwd=tmp_path)
    assert os.getpgid(p.pid) == p.pid and os.getsid(p.pid) == p.pid
    assert p.poll() is None
    p.kill()
    assert p.wait(30) == -signal.SIGKILL
    q = _popen(server, ["run", str(EXPERIMENTS / "headline.yaml"), "--out", str(tmp_path), "-q",
                        "--set", "simulation.t_end=3000"], cwd=tmp_path)
    os.killpg(q.pid, signal.SIGTERM)
    out, err = q.communicate(timeout=60)
    assert q.returncode in (143, -signal.SIGTERM), (q.returncode, err[-1000:])


def test_a_timeout_raises_and_leaves_no_process(server, tmp_path):
    t0 = time.monotonic()
    with pytest.raises(subprocess.TimeoutExpired):
        fork.run([*CLI, "run", str(EXPERIMENTS / "headline.yaml"), "--out", str(tmp_path), "-q",
                  "--set", "simulation.t_end=3000"], cwd=tmp_path, env=server.env, capture_output=True,
                 text=True, timeout=1.0)
    assert time.monotonic() - t0 < 30
    assert _grandchildren(server.proc.pid) == []      # the command (a child of a monitor) is gone


def _grandchildren(root: int) -> list[int]:
    """The live processes whose parent's parent is ``root`` (the commands the server's monitors run)."""
    def ppids():
        out = {}
        for d in filter(str.isdigit, os.listdir("/proc")):
            try:
                with open(f"/proc/{d}/stat") as f:
                    st = f.read().split(")")[-1].split()
            except (OSError, ValueError):
                continue
            if st[0] != "Z":
                out[int(d)] = int(st[1])
        return out

    m = ppids()
    return [p for p, pp in m.items() if m.get(pp) == root]


def test_the_child_has_the_environment_and_folder_given(server, tmp_path):
    """`nfexp fmu export ... -o rel` writes relative to the cwd given; an env var the command reads
    (NFEXP_FMU_SOURCES: a missing folder is an error naming it) is the one given."""
    env = {**server.env, "NFEXP_FMU_SOURCES": str(tmp_path / "no-such-sources")}
    args = ["fmu", "export", "controller", str(EXPERIMENTS / "headline.yaml"), "-o", "out/c.fmu"]
    real, (code, out, err) = _both(args, tmp_path, env=env)
    assert (code, out, err) == (real.returncode, real.stdout, real.stderr)
    assert code != 0 and "no-such-sources" in err, err
    p = fork.run([*CLI, "schema"], cwd=tmp_path, env=server.env, capture_output=True, text=True, timeout=60)
    assert p.returncode == 0 and '"type": "object"' in p.stdout


def test_the_fallback_runs_when_asked(server, monkeypatch, tmp_path):
    """NFEXP_TEST_FORK=0, an env changing what is read at start-up, or not the CLI: a real subprocess."""
    assert fork.servable([*CLI, "--version"], env=server.env)
    assert not fork.servable([*CLI, "--version"], env={**server.env, "NUMBA_DISABLE_JIT": "1"})
    assert not fork.servable([*CLI, "--version"], env={**server.env, "NFEXP_JIT": "0"})
    assert not fork.servable([sys.executable, "-c", "pass"])
    assert not fork.servable([*CLI, "--version"], preexec_fn=lambda: None)
    (tmp_path / "yaml.py").write_text("")
    assert not fork.servable([*CLI, "--version"], cwd=tmp_path, env=server.env)
    monkeypatch.setenv("NFEXP_TEST_FORK", "0")
    assert isinstance(fork.Popen([*CLI, "--version"], stdout=subprocess.DEVNULL, cwd=ROOT), subprocess.Popen)
    p = fork.run([sys.executable, "-c", "import os; print(os.getppid())"], capture_output=True, text=True)
    assert int(p.stdout) == os.getpid()
