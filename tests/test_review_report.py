"""The HTML report of a run, a sweep and a study: self-contained (figures embedded, nothing
fetched), the metrics and config in it, and it renders in headless Chromium (Debian's
``chromium``; skipped without it, a failure under CI=true) with every figure decoded, no console
message, and a screenshot that shows the figures' pixels."""
from __future__ import annotations

import base64
import io
import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import pandas as pd
from typer.testing import CliRunner

from _review import _rerun_home, runs, study, sweep  # noqa: F401  (fixtures)

runner = CliRunner()
C0 = (0x1F, 0x77, 0xB4)      # the style's first colour (nfexp/review/paper.mplstyle)


def chromium() -> str:
    from conftest import need

    need(lambda: shutil.which("chromium") or shutil.which("chromium-browser"), "Debian: apt-get install -y chromium",
         name="headless Chromium")
    return shutil.which("chromium") or shutil.which("chromium-browser")


def render(page: Path, tmp: Path, shot: Path | None = None, size=(1200, 2400)):
    """(the DOM after load, console lines) of a page in headless Chromium; with ``shot``, a PNG too."""
    base = [chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
            "--no-first-run", f"--user-data-dir={tmp / 'chromium-profile'}", "--enable-logging=stderr", "--v=0",
            "--virtual-time-budget=5000"]
    url = page.resolve().as_uri()
    res = subprocess.run(base + ["--dump-dom", url], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr[-2000:]
    console = [ln for ln in res.stderr.splitlines() if ":CONSOLE" in ln]
    if shot is not None:
        r2 = subprocess.run(base + [f"--window-size={size[0]},{size[1]}", "--hide-scrollbars",
                                    f"--screenshot={shot}", url], capture_output=True, text=True, timeout=120)
        assert r2.returncode == 0 and shot.exists(), r2.stderr[-2000:]
    return res.stdout, console


def _imgs(html: str) -> list[bytes]:
    return [base64.b64decode(m) for m in re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', html)]


def test_a_tuning_report_shows_the_best_trial_and_the_history(tmp_path):
    from _review import write_tuning
    from nfexp.cli import app

    folder = write_tuning(tmp_path / "t")
    tab = pd.read_parquet(folder / "summary.parquet")
    result = runner.invoke(app, ["report", str(folder)])
    assert result.exit_code == 0, result.output
    html = (folder / "report.html").read_text()
    assert "<title>nfexp tune: tune-kf</title>" in html
    b = tab[tab.feasible].sort_values("objective").iloc[0]
    best = html[html.index('<table id="best-trial">'):]
    assert f"<td>{int(b['trial'])}</td>" in best[:best.index("</table>")]
    trials = html[html.index("<h2>Trials"):html.index("<h2>Figures")]
    feas = re.findall(r"<td[^>]*>(yes|no)</td>", trials)
    assert feas == ["yes"] * int(tab.feasible.sum()) + ["no"] * int((~tab.feasible).sum())   # feasible first
    assert {"tune_history", "tune_importance", "tune_best"} <= set(re.findall(r'<figure id="([^"]+)"', html))
    dom, console = render(folder / "report.html", tmp_path)
    assert console == [] and 'data-page-overflow="0"' in dom and 'data-tables-clipped="0"' in dom


def test_the_console_check_can_fail(tmp_path):
    """A page with an undecodable figure: the report's check marks it and logs to the console."""
    from nfexp.review.report import _CHECK

    page = tmp_path / "bad.html"
    wide = "<table><tr>" + "<td>a wide cell of a table</td>" * 60 + "</tr></table>"
    page.write_text(f'<html><body><div style="max-width: 600px">{wide}</div><img src="data:image/png;base64,AAAA">'
                    f'{_CHECK}</body></html>')
    dom, console = render(page, tmp_path)
    assert 'data-figures-shown="0"' in dom and 'data-tables-clipped="1"' in dom and 'data-page-overflow="1"' in dom
    assert any("figure(s) not shown" in ln for ln in console), console


def test_run_report_self_contained_and_rendered(runs, tmp_path):
    from PIL import Image

    from nfexp.cli import app

    folder = runs[0]
    out = tmp_path / "r.html"
    result = runner.invoke(app, ["report", str(folder), "-o", str(out)])
    assert result.exit_code == 0, result.output
    html = out.read_text()
    # self-contained: no link, script or image from anywhere else
    assert not re.search(r'(src|href)="(?!data:)', html)
    imgs = _imgs(html)
    assert len(imgs) == 4 and all(b.startswith(b"\x89PNG") for b in imgs)
    m = json.loads((folder / "metrics.json").read_text())
    # the metrics in the display units of the CLI and the figures: rad shown in mrad
    assert f"<td>{1e3 * m['e_rms']:.4g}</td><td class=\"l\">mrad</td>" in html
    assert f"<td>{m['force_err_rms_pct']:.4g}</td><td class=\"l\">%</td>" in html
    assert "K_D: [20.0, 20.0]" in html                      # the resolved config
    shot = tmp_path / "r.png"
    dom, console = render(out, tmp_path, shot)
    assert 'data-figures-shown="4"' in dom and 'data-page-overflow="0"' in dom and 'data-tables-clipped="0"' in dom
    assert console == []
    # the screenshot shows the figures: many pixels of the figures' first colour, as in the PNGs
    img = np.asarray(Image.open(shot).convert("RGB")).astype(int)
    blue = np.all(np.abs(img - C0) <= 10, axis=2).sum()
    fig = np.asarray(Image.open(io.BytesIO(imgs[1])).convert("RGB")).astype(int)
    in_fig = np.all(np.abs(fig - C0) <= 10, axis=2).sum()
    assert in_fig > 500 and blue > 0.2 * in_fig * min(1.0, 1100 / fig.shape[1]) ** 2, (blue, in_fig)
    assert (img.min(axis=2) < 200).mean() > 0.01              # not a blank page (line plots are mostly white)


@pytest.mark.parametrize("which", ["sweep", "study"])
def test_sweep_and_study_reports(which, sweep, study, tmp_path):
    from nfexp.cli import app

    folder = sweep if which == "sweep" else study
    result = runner.invoke(app, ["report", str(folder)])
    assert result.exit_code == 0, result.output
    out = Path(result.stdout.strip())
    assert out == folder / "report.html"
    html = out.read_text()
    n = 3 if which == "sweep" else 1
    assert len(_imgs(html)) == n
    assert html.count("<tr>") >= 1 + 4                          # the table: a row per run
    if which == "sweep":
        assert "failed" in html and "controller.gains.Lambda" in html
    else:
        assert "torque-step" in html and "baseline-pd" in html
    dom, console = render(out, tmp_path)
    assert f'data-figures-shown="{n}"' in dom and console == []
    assert 'data-page-overflow="0"' in dom and 'data-tables-clipped="0"' in dom
    # the numbers of the table are the summary's, in display units, the rank first and sorted
    tab = pd.read_parquet(folder / ("summary.parquet" if which == "sweep" else "study.parquet"))
    if which == "sweep":
        table = html[html.index("<h2>Runs"):html.index("<h2>Figures")]
        rows = re.findall(r"<tr>(.*?)</tr>", table)
        assert "force err RMS [%]" in rows[0] and "e RMS [mrad]" in rows[0] and ">K_F<" in rows[0]
        first = [re.findall(r"<td[^>]*>(.*?)</td>", r)[0] for r in rows[1:]]
        want = [f"{v:.4g}" for v in sorted(tab["force_err_rms_pct"].dropna())]
        assert first == want + ["-"] * int(tab["force_err_rms_pct"].isna().sum())
        for v in tab["e_rms"].dropna():
            assert f">{1e3 * v:.4g}<" in table
    else:
        assert "(in parentheses: the ratio to baseline-pd)" in html
        sel = lambda s, c: tab[(tab.scenario == s) & (tab.controller == c)]["force_err_rms_pct"].iloc[0]
        r = sel("torque-step", "headline") / sel("torque-step", "baseline-pd")
        assert f"{sel('torque-step', 'headline'):.3g} ({r:.2g}x)" in html


def test_report_bad_input(tmp_path):
    from nfexp.cli import app

    (tmp_path / "x").mkdir()
    result = runner.invoke(app, ["report", str(tmp_path / "x")])
    assert result.exit_code == 2
    assert result.stderr.startswith("error: ") and len(result.stderr.splitlines()) == 1
    assert list((tmp_path / "x").iterdir()) == []
