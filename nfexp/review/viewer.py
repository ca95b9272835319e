"""The Rerun viewer: opening recordings, and headless screenshots of the default layout.

The viewer is the ``rerun`` binary that the rerun-sdk wheel ships (``rerun_cli/rerun``).  A
screenshot runs it headless (``--headless --renderer vulkan``), which needs a Vulkan driver: on
Debian, ``apt-get install -y mesa-vulkan-drivers`` (the software rasteriser lavapipe is enough).
Without one, :func:`screenshot` says so instead of hanging or writing a blank picture.
"""
from __future__ import annotations

import os
import shutil
import socket
import subprocess
import time
from pathlib import Path

from .entities import TIMELINE
from .folders import ReviewError, TableFolder, kind_of

ICD_DIRS = ("/usr/share/vulkan/icd.d", "/etc/vulkan/icd.d", "/usr/local/share/vulkan/icd.d")
INSTALL_VULKAN = "install a Vulkan driver: on Debian, apt-get install -y mesa-vulkan-drivers"


class ToolMissing(ReviewError):
    """A program this needs is not installed (the message says what to install)."""


def rerun_binary() -> Path:
    """The viewer binary of the installed rerun-sdk wheel (or a ``rerun`` on PATH)."""
    try:
        import rerun_cli

        b = Path(rerun_cli.__file__).with_name("rerun")
        if b.is_file() and os.access(b, os.X_OK):
            return b
    except ImportError:
        pass
    w = shutil.which("rerun")
    if w:
        return Path(w)
    raise ToolMissing("the Rerun viewer is not installed: pip install rerun-sdk (it ships the viewer)")


def vulkan_drivers() -> list[Path]:
    """Vulkan ICD manifests found (``VK_ICD_FILENAMES`` / ``VK_DRIVER_FILES`` first)."""
    env = os.environ.get("VK_DRIVER_FILES") or os.environ.get("VK_ICD_FILENAMES")
    if env:
        return [Path(p) for p in env.split(os.pathsep) if Path(p).is_file()]
    out = []
    for d in ICD_DIRS:
        if os.path.isdir(d):
            out += sorted(Path(d).glob("*.json"))
    return out


def recordings(paths, make: bool = True) -> list[Path]:
    """The ``.rrd`` files of the given runs, sweeps, studies or files (made where missing)."""
    from .rerun import RRD, write_recording

    out: list[Path] = []
    for p in map(Path, paths):
        kind = kind_of(p)
        if kind == "rrd":
            out.append(p)
            continue
        runs = [p] if kind == "run" else TableFolder.read(p).run_paths()
        if not runs:
            raise ReviewError(f"{p}: no run folders inside")
        for r in runs:
            f = r / RRD
            if not f.exists():
                if not make:
                    raise ReviewError(f"{f}: missing (make it with nfexp rerun {r})")
                write_recording(r)
            out.append(f)
    return out


def viewer_command(files, web: bool = False, port: int | None = None) -> list[str]:
    """The command line that opens the files in one viewer (``--web-viewer``: served over HTTP on
    ``port``, 9090 by default, for a browser)."""
    cmd = [str(rerun_binary())]
    if web:
        cmd.append("--web-viewer")
        if port is not None:
            cmd += ["--web-viewer-port", str(port), "--port", "auto"]
    return cmd + [str(f) for f in files]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def screenshot(rrd: str | Path, out: str | Path, size: tuple[int, int] = (1600, 900), wait: float = 1.0,
               timeout: float = 60.0, time_s: float | None = None) -> Path:
    """Render the recording's default layout headless to a PNG at ``out``.

    Starts the viewer headless on a free local port, opens the file, waits until it has loaded
    (and ``wait`` seconds more for the views to settle), puts the time cursor at ``time_s``
    (default: the end of the recording), saves the screenshot and stops the viewer.
    ``out`` must be absent or a regular file (it is replaced; a device never is).
    """
    from ..runs.files import output_problem

    why = output_problem(out)
    if why:
        raise ReviewError(f"-o {out}: {why}")
    if not vulkan_drivers():
        raise ToolMissing(f"no Vulkan driver found (looked in {', '.join(ICD_DIRS)}): {INSTALL_VULKAN}")
    import rerun

    # rerun-sdk 0.46 renamed rerun.experimental.ViewerClient to rerun.Viewer (the old name warns)
    ViewerClient = getattr(rerun, "Viewer", None)
    if ViewerClient is None or not hasattr(ViewerClient, "save_screenshot"):
        from rerun.experimental import ViewerClient

    binary = rerun_binary()
    rrd, out = Path(rrd).resolve(), Path(out).resolve()
    out.parent.mkdir(parents=True, exist_ok=True)
    port = _free_port()
    cmd = [str(binary), "--headless", "--renderer", "vulkan", "--window-size", f"{size[0]}x{size[1]}",
           "--port", str(port), "--bind", "127.0.0.1", "--hide-welcome-screen"]
    err = out.with_name(out.name + ".viewer.log")
    deadline = time.monotonic() + timeout
    with open(err, "w") as log:
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=log, stdin=subprocess.DEVNULL)
    try:
        client = None
        while time.monotonic() < deadline:
            if proc.poll() is not None:
                raise ReviewError(f"the headless viewer exited ({proc.returncode}): {_tail(err)}; {INSTALL_VULKAN}")
            try:
                client = ViewerClient.connect(f"rerun+http://127.0.0.1:{port}/proxy")
                client.get_state()
                break
            except Exception:  # not listening yet
                client = None
                time.sleep(0.2)
        if client is None:
            raise ReviewError(f"the headless viewer did not answer within {timeout:g} s")
        client.open(str(rrd))
        st = client.get_state()
        while (st.loading or not st.recordings) and time.monotonic() < deadline:
            time.sleep(0.2)
            st = client.get_state()
        if st.loading or not st.recordings:
            raise ReviewError(f"{rrd}: the viewer did not finish loading within {timeout:g} s")
        rec = st.recordings[-1]
        tl = next((t for t in rec.timelines if t.name == TIMELINE), None)
        if tl is not None:
            t_ns = tl.end if time_s is None else int(round(time_s * 1e9))
            client.set_time(TIMELINE, duration=t_ns / 1e9, play_state="paused")
        time.sleep(max(0.0, wait))
        if out.exists():
            out.unlink()
        client.save_screenshot(str(out))
        t_end = time.monotonic() + 10
        while not out.exists() and time.monotonic() < t_end:
            time.sleep(0.1)
        if not out.exists():
            raise ReviewError(f"{out}: the viewer did not write the screenshot")
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
    err.unlink(missing_ok=True)
    return out


def _tail(path: Path, n: int = 300) -> str:
    try:
        return path.read_text()[-n:].replace("\n", " ").strip()
    except OSError:
        return ""
