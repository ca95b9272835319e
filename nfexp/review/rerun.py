"""The Rerun recording of a run folder: ``run.rrd``, made from the folder's files alone.

:func:`write_recording` reads ``config.resolved.yaml``, ``timeseries.parquet``,
``rulebase.parquet`` and ``metrics.json`` and writes one recording (application id ``nfexp``,
recording id = the run id, so the runs of a sweep open side by side in one viewer) with the
default blueprint of :mod:`nfexp.review.blueprint` embedded.  Everything is sent in bulk with
``send_columns`` on the duration timeline ``t`` (nanoseconds): per-row logging is some 300x
slower.

Contents (entity tree in :mod:`nfexp.review.entities`):

* every column of the signal table as a scalar series, named ``column [unit]`` from the layout;
* what the paper's figures plot, in the figures' units (:mod:`nfexp.runs.display`), for the
  panels: the tip's desired speed R dphi_d [m/s] (Fig. 4a), e [mrad] and de [mrad/s] (Fig. 6a);
* the run's metrics as text, in their display units;
* the rule base as it learns: per subsystem k, its weights ``/nf/g<k>/W``, centres ``c1, c2`` and
  widths ``r1, r2`` (one series per rule), and the membership functions of each input,
  mu(x) = exp(-r^2 (x - c)^2) (eq. 4.4), one curve per rule, as line strips that move;
* the arm in the plane: links from the base through the elbow l1 (cos q1, sin q1) to the tip
  (x, y) (eq. 2.1), the joints, the constraint circle of radius R (eq. 2.2), the desired tip
  R (cos phi_d, sin phi_d), the tip's path, and the contact force the environment applies to the
  tip, 2 lam (x, y) [N] (the gradient of h times lam), drawn as an arrow at a stated scale.
"""
from __future__ import annotations

import math
import os
import time
from pathlib import Path

import numpy as np

from ..runs.display import metric_scale, metric_unit, signal_scale, signal_shown_unit
from ..runs.files import output_problem
from .entities import (APP_ID, ARM_ENTITIES, DISPLAY, PLANE, SUMMARY, TIMELINE, mf_entity, rule_columns,
                       rule_entity, signal_entity, signal_label, signal_unit)
from .folders import RunFolder, ReviewError

RRD = "run.rrd"

#: how the membership-function curves are sampled (the rule-base series keep every row)
MF_FRAMES = 200          # at most this many instants of the curves
MF_POINTS = 41           # points per curve


def _time_column(t: np.ndarray):
    import rerun as rr

    ns = np.rint(np.asarray(t, dtype=np.float64) * 1e9).astype(np.int64).astype("timedelta64[ns]")
    return [rr.TimeColumn(TIMELINE, duration=ns)]


def mf_grid(c: np.ndarray, r: np.ndarray, n: int = MF_POINTS) -> np.ndarray:
    """x values on which the membership functions of one input are drawn [input unit]: the centres'
    range over the whole run, widened by a quarter of it (or by 2/r when all centres coincide)."""
    lo, hi = float(np.nanmin(c)), float(np.nanmax(c))
    span = hi - lo
    if not np.isfinite(span) or span <= 0:
        rr_ = float(np.nanmax(np.abs(r))) if np.isfinite(np.nanmax(np.abs(r))) else 1.0
        span = 4.0 / rr_ if rr_ > 0 else 1.0
        lo, hi = lo - span / 4, hi + span / 4
    return np.linspace(lo - 0.25 * span, hi + 0.25 * span, n)


def membership(x: np.ndarray, c: np.ndarray, r: np.ndarray) -> np.ndarray:
    """mu(x) = exp(-r^2 (x - c)^2) (eq. 4.4), broadcast: c, r (..., rules), x (points) -> (..., rules, points)."""
    d = x[None, None, :] - c[..., None]
    return np.exp(-(r[..., None] ** 2) * d * d)


def write_recording(folder: str | Path, path: str | Path | None = None) -> Path:
    """Write the recording of the run folder ``folder`` to ``path`` (default ``folder/run.rrd``).

    The file appears complete or not at all (written under a temporary name, then renamed).
    Raises :class:`~nfexp.review.folders.ReviewError` when the folder cannot be read.
    """
    import rerun as rr

    from .blueprint import default_blueprint

    run = RunFolder(folder)
    sig = run.signals
    rb = run.rulebase
    sizes = run.rule_sizes
    subs = run.subsystems()
    l1, l2, R = run.geometry()
    out = Path(path) if path is not None else run.path / RRD
    why = output_problem(out)
    if why:
        raise ReviewError(f"-o {path}: {why}" if path is not None else f"{out}: {why}")
    tmp = out.with_name(out.name + ".partial")
    est = run.compensator() == "regressor"          # a_hat, not a rule base, is what it adapts
    t = sig["t"].to_numpy(np.float64) if len(sig) else np.zeros(0)
    t_end = float(np.nanmax(t)) if len(t) and np.isfinite(t).any() else None
    bp = default_blueprint(run.n_sub, 0 if est else len(sizes), 1.15 * (l1 + l2), estimate=est, t_end=t_end)

    rec = rr.RecordingStream(APP_ID, recording_id=run.run_id)
    try:
        rec.save(tmp, default_blueprint=bp)
        rec.send_recording_name(f"{run.name} {run.run_id}")
        _summary(rec, run)
        if len(sig):
            idx = _time_column(sig["t"].to_numpy())
            _signals(rec, sig, idx)
            _display(rec, sig, idx, R)
            _arm(rec, sig, idx, l1, R)
        if rb is not None and len(rb) and est:
            _estimate(rec, rb)
        elif rb is not None and len(rb):
            _rulebase(rec, rb, sizes, subs)
        rec.flush()
    except BaseException:
        rec.disconnect()
        _unlink(tmp)
        raise
    rec.disconnect()
    os.replace(tmp, out)
    return out


def _unlink(p: Path) -> None:
    try:
        os.unlink(p)
    except OSError:
        pass


def _summary(rec, run: RunFolder) -> None:
    import rerun as rr

    lines = [f"# {run.name}", "", f"run `{run.run_id}`, status **{run.status}**"]
    msg = run.record.get("message")
    if msg:
        lines.append(f"({msg})")
    if run.metrics:
        lines += ["", "| metric | value | unit |", "|---|---|---|"]
        lines += [f"| {k} | {v * metric_scale(k):.4g} | {metric_unit(k)} |"
                  if isinstance(v, (int, float)) and not isinstance(v, bool) else f"| {k} | {v} | {metric_unit(k)} |"
                  for k, v in run.metrics.items()]
    rec.log(SUMMARY, rr.TextDocument("\n".join(lines), media_type="text/markdown"), static=True)


def _signals(rec, sig, idx) -> None:
    import rerun as rr

    for col in sig.columns:
        if col == "t":
            continue
        ent = signal_entity(col)
        rec.log(ent, rr.SeriesLines(names=signal_label(col)), static=True)
        rec.send_columns(ent, indexes=idx, columns=rr.Scalars.columns(scalars=sig[col].to_numpy(np.float64)))


def _display(rec, sig, idx, R: float) -> None:
    """The panels' quantities as the figures show them: R dphi_d = R dtheta_d [m/s] (Fig. 4a; the
    tip's desired speed along the circle of radius R, eq. 2.2), e and de in mrad, mrad/s (Fig. 6a)."""
    import rerun as rr

    series = {"R_dphi_d": ("R dphi_d [m/s]", R * sig["dtheta_d"].to_numpy(np.float64))}
    for col in ("e", "de"):
        unit = signal_shown_unit(col, signal_unit(col)[0])
        series[col] = (f"{col} [{unit}]", signal_scale(col) * sig[col].to_numpy(np.float64))
    for name, (label, vals) in series.items():
        rec.log(DISPLAY[name], rr.SeriesLines(names=label), static=True)
        rec.send_columns(DISPLAY[name], indexes=idx, columns=rr.Scalars.columns(scalars=vals))


def _arm(rec, sig, idx, l1: float, R: float) -> float:
    import rerun as rr

    n = len(sig)
    q1 = sig["q1"].to_numpy(np.float64)
    tip = np.stack([sig["x"].to_numpy(np.float64), sig["y"].to_numpy(np.float64)], axis=1)
    elbow = np.stack([l1 * np.cos(q1), l1 * np.sin(q1)], axis=1)
    chain = np.stack([np.zeros_like(tip), elbow, tip], axis=1)             # (n, 3, 2): base, elbow, tip
    phi_d = sig["phi_d"].to_numpy(np.float64)
    tip_d = np.stack([R * np.cos(phi_d), R * np.sin(phi_d)], axis=1)
    lam = sig["lam"].to_numpy(np.float64)
    force = 2.0 * lam[:, None] * tip                                         # N, the environment on the tip
    fmax = float(np.nanmax(np.abs(sig["F_tip"].to_numpy(np.float64)))) if n else 0.0
    scale = 0.3 * R / fmax if fmax > 0 and math.isfinite(fmax) else 1.0    # m of arrow per N

    rec.log(PLANE, rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)    # the viewer's 2-D y points down
    ang = np.linspace(0.0, 2.0 * np.pi, 361)
    rec.log(ARM_ENTITIES["constraint"], rr.LineStrips2D([np.stack([R * np.cos(ang), R * np.sin(ang)], 1)],
                                                        colors=[[120, 120, 120]], radii=[-1.0]), static=True)
    good = np.all(np.isfinite(tip), axis=1)
    rec.log(ARM_ENTITIES["path"], rr.LineStrips2D([tip[good]], colors=[[90, 160, 255]], radii=[-1.0]), static=True)
    rec.log(ARM_ENTITIES["links"], rr.LineStrips2D.from_fields(colors=[[230, 230, 230]], radii=[-2.5]), static=True)
    rec.send_columns(ARM_ENTITIES["links"], indexes=idx, columns=rr.LineStrips2D.columns(strips=chain))
    rec.log(ARM_ENTITIES["joints"], rr.Points2D.from_fields(colors=[[255, 200, 60]], radii=[-5.0]), static=True)
    rec.send_columns(ARM_ENTITIES["joints"], indexes=idx,
                     columns=rr.Points2D.columns(positions=chain.reshape(-1, 2)).partition([3] * n))
    rec.log(ARM_ENTITIES["tip"], rr.Points2D.from_fields(colors=[[90, 160, 255]], radii=[-4.5]), static=True)
    rec.send_columns(ARM_ENTITIES["tip"], indexes=idx, columns=rr.Points2D.columns(positions=tip))
    rec.log(ARM_ENTITIES["tip_desired"], rr.Points2D.from_fields(colors=[[80, 220, 120]], radii=[-7.0]), static=True)
    rec.send_columns(ARM_ENTITIES["tip_desired"], indexes=idx, columns=rr.Points2D.columns(positions=tip_d))
    rec.log(ARM_ENTITIES["force"], rr.Arrows2D.from_fields(colors=[[255, 90, 90]], radii=[-2.0]),
            static=True)
    rec.send_columns(ARM_ENTITIES["force"], indexes=idx,
                     columns=rr.Arrows2D.columns(origins=tip, vectors=force * scale))
    return scale


def _estimate(rec, rb) -> None:
    """The regressor law's a_hat1..a_hat7 (the first seven W columns: nfexp.models.controller)."""
    import rerun as rr

    from .entities import A_HAT

    cols = [c for c in rb.columns if c.startswith("W_")][:7]
    rec.log(A_HAT, rr.SeriesLines(names=[f"a_hat{i}" for i in range(1, len(cols) + 1)]), static=True)
    rec.send_columns(A_HAT, indexes=_time_column(rb["t"].to_numpy(np.float64)),
                     columns=rr.Scalars.columns(scalars=rb[cols].to_numpy(np.float64)))


def _rulebase(rec, rb, sizes: list[int], subs: list[dict]) -> None:
    import rerun as rr

    t = rb["t"].to_numpy(np.float64)
    idx = _time_column(t)
    frames = np.unique(np.linspace(0, len(t) - 1, min(MF_FRAMES, len(t))).round().astype(int))
    idx_mf = _time_column(t[frames])
    for k, n in enumerate(sizes, start=1):
        names = {"W": [f"w{j}" for j in range(1, n + 1)],
                 "c1": [f"c{j},1" for j in range(1, n + 1)], "c2": [f"c{j},2" for j in range(1, n + 1)],
                 "r1": [f"r{j},1" for j in range(1, n + 1)], "r2": [f"r{j},2" for j in range(1, n + 1)]}
        for block, nm in names.items():
            ent = rule_entity(k, block)
            vals = rb[rule_columns(k, n, block)].to_numpy(np.float64)
            rec.log(ent, rr.SeriesLines(names=[f"g{k} {x}" for x in nm]), static=True)
            rec.send_columns(ent, indexes=idx, columns=rr.Scalars.columns(scalars=vals))
        info = subs[k - 1] if k - 1 < len(subs) else {"inputs": ["x1", "x2"]}
        for i in (1, 2):
            c = rb[rule_columns(k, n, f"c{i}")].to_numpy(np.float64)
            r = rb[rule_columns(k, n, f"r{i}")].to_numpy(np.float64)
            x = mf_grid(c, r)
            mu = membership(x, c[frames], r[frames])                          # (frames, rules, points)
            strips = np.empty(mu.shape + (2,), dtype=np.float32)
            strips[..., 0] = x[None, None, :]
            strips[..., 1] = mu
            ent = mf_entity(k, i)
            lo, hi = float(x[0]), float(x[-1])
            sx = 1.0 / (hi - lo)
            # display frame: the input's range onto [0, 1] (input 2 beside it at [1.25, 2.25]), mu up
            rec.log(ent, rr.Transform3D(translation=[-lo * sx + 1.25 * (i - 1), 0.0, 0.0], scale=[sx, -1.0, 1.0]),
                    static=True)
            sig_name = info["inputs"][i - 1] if len(info.get("inputs", [])) >= i else f"x{i}"
            unit = signal_unit(sig_name)[0]
            rec.log(f"{ent}/frame", rr.Boxes2D(mins=[[lo, 0.0]], sizes=[[hi - lo, 1.0]], colors=[[110, 110, 110]],
                                              labels=[f"x{i} = {sig_name} [{unit}]: {lo:.3g} .. {hi:.3g}"]),
                    static=True)
            rec.log(ent, rr.LineStrips2D.from_fields(radii=[0.0], labels=[f"rule {j}" for j in range(1, n + 1)],
                                                     show_labels=False), static=True)
            rec.send_columns(ent, indexes=idx_mf,
                             columns=rr.LineStrips2D.columns(strips=strips.reshape(-1, MF_POINTS, 2))
                             .partition([n] * len(frames)))


def recording_info(path: str | Path) -> dict:
    """Small facts about a recording file (size, and whether it exists) for run records."""
    p = Path(path)
    return {"file": p.name, "bytes": p.stat().st_size if p.exists() else None}


def record_hook(folder: Path, exp) -> dict | None:
    """The run-folder step ``recording`` (:func:`nfexp.review.after_hooks`): ``output.rerun`` -> ``run.rrd``.

    Returns what goes into ``run.json`` under ``recording`` (None when not asked for); a failure
    to record never fails the run: :func:`nfexp.runs.folder.run_after_hook` reports it there.
    """
    if not getattr(getattr(exp, "output", None), "rerun", False):
        return None
    t0 = time.perf_counter()
    out = write_recording(folder)  # what it raises, runs.folder.run_after_hook records as failed
    return {"status": "ok", **recording_info(out), "wall_s": time.perf_counter() - t0}
