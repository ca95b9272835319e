"""Opening a study folder (new, resumed, refused or started over) and running a list of runs in it.

Shared by sweeps and disturbance studies (tuning opens its folder the same way):

* a folder holding the same definition is resumed (finished runs are kept, the rest run);
* one holding another definition is refused (:class:`Refused`), or cleared with ``force``;
* a folder that holds anything else (not a study of this kind) is refused, even with ``force``;
* a folder another process is running is refused (its lock is held).
"""
from __future__ import annotations

import json
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

from ..runs.files import write_json
from .campaign import Campaign, Outcome, info_common
from .executors import make_executor
from .frames import base_row, frame
from .store import Busy, StudyFolder, now_utc

#: the files a study writes in its folder (what --force removes)
OWN_FILES = ("sweep.json", "summary.parquet", "study.json", "study.parquet", "plan.json", "study.md",
             "optuna.db", "best.yaml", "history.png", "history.md", "report.html")
#: the folders a study writes in its folder (what --force removes too): run folders, figures, the dataset
OWN_FOLDERS = ("runs", "figures", "summary", "timeseries", "configs")


class Refused(Exception):
    """The folder cannot take this study: one line per problem."""

    def __init__(self, problems):
        self.problems = [problems] if isinstance(problems, str) else list(problems)
        super().__init__("\n".join(self.problems))


@dataclass
class Options:
    jobs: int | None = None
    dask: str | None = None
    dask_files: str = "shared"
    fail_fast: bool = False
    force: bool = False
    stale_after: float = 3600.0
    retry_failed: bool = False


#: the most local worker processes per core (more only cost memory)
MAX_JOBS_PER_CORE = 4


def connect(opts: Options):
    """The Dask executor of the options, connected now (None for the local pool): a scheduler that
    cannot be reached is refused before anything is written."""
    if opts.dask is None:
        cores = os.cpu_count() or 1
        if opts.jobs is not None and opts.jobs > MAX_JOBS_PER_CORE * cores:
            raise Refused(f"--jobs {opts.jobs}: more than {MAX_JOBS_PER_CORE} worker processes per core "
                          f"({cores} cores here); use --dask for more")
        return None
    from .executors import DaskPool

    try:
        return DaskPool(opts.dask, opts.jobs or os.cpu_count() or 1, opts.dask_files)
    except Exception as ex:  # noqa: BLE001 - an address, a network or a cluster that does not answer
        raise Refused(f"--dask {opts.dask}: cannot start or reach the Dask scheduler "
                      f"({type(ex).__name__}: {str(ex).splitlines()[0] if str(ex) else ''})") from None


def writable(path: Path) -> str | None:
    """Why a study folder cannot be made at ``path`` (None if it can); creates nothing."""
    probe = Path(path)
    while not probe.exists():
        if probe.parent == probe:
            return "no existing parent folder"
        probe = probe.parent
    if not probe.is_dir():
        return f"{probe} is not a folder"
    if not os.access(probe, os.W_OK | os.X_OK):
        return f"{probe} is not writable"
    return None


def open_folder(store: StudyFolder, definition_hash: str, force: bool, what: str, also: tuple = ()) -> dict | None:
    """Lock the folder for this definition; returns the existing description (None if new).
    ``also``: hashes an earlier nfexp gave the same definition (a folder holding one is resumed).

    Nothing is written before every check passed, except the lock file of the folder.
    """
    why = writable(store.path)
    if why:
        raise Refused(f"{store.path}: cannot write the {what} there ({why})")
    existing = store.info()
    other = store.other_content()
    damaged = False
    if store.path.exists() and not store.path.is_dir():
        raise Refused(f"{store.path}: not a folder")
    if existing is not None:
        if existing.get("kind") != store.kind:
            raise Refused(f"{store.path}: holds a {existing.get('kind', 'different')} study, not a {store.kind}: "
                          f"give another folder (--out)")
        if existing.get("definition_hash") not in (definition_hash, *also) and not force:
            n_old = (existing.get("progress") or {}).get("total", "?")
            raise Refused(f"{store.path}: holds another {what} ({existing.get('name', '?')}, {n_old} runs, created "
                          f"{existing.get('created_utc', '?')}) whose definition differs from this one: "
                          f"use --force to start over, or --out for another folder")
    elif store.info_path.exists() and not [o for o in other if o not in OWN_FILES + OWN_FOLDERS]:
        # ours, but its description is damaged (truncated, not JSON): only --force can start over
        damaged = True
        if not force:
            raise Refused(f"{store.info_path}: damaged (not readable JSON), so the {what} cannot be resumed: "
                          f"--force starts over in this folder (its runs are deleted), or give another folder (--out)")
    elif other:
        raise Refused(f"{store.path}: exists and is not a {what} folder (it holds {', '.join(other[:5])}"
                      f"{' ...' if len(other) > 5 else ''}): give an empty or new folder (--out)")
    try:
        store.lock()
    except Busy as ex:
        raise Refused(str(ex)) from None
    if force and (existing is not None or damaged):
        for name in OWN_FILES:
            p = store.path / name
            if p.exists():
                p.unlink()
        for name in OWN_FOLDERS:
            shutil.rmtree(store.path / name, ignore_errors=True)
        existing = None
    return existing


def write_plan(store: StudyFolder, specs, label_columns: list[str]) -> None:
    """``plan.json``: every planned run (index, id, experiment name, swept values), written once."""
    write_json(store.path / "plan.json", {
        "columns": label_columns,
        "runs": [{"index": s.index, "run_id": s.run_id, "name": s.name, "labels": s.labels} for s in specs]})


@dataclass
class StudyRun:
    """What :func:`run_study` needs besides the runs: names, the description's own fields."""

    kind: str
    name: str
    label_columns: list[str]
    definition_hash: str
    extra: dict = field(default_factory=dict)
    what: str = "sweep"
    keep: str = "full"                  # full: a run folder each; summary | decimated: the dataset
    decimate_hz: float = 100.0
    batch_runs: int | None = None       # runs per batch of the dataset (default: about 1 % of the runs, 16 .. 256)


def run_study(store: StudyFolder, study: StudyRun, specs, opts: Options, stop=None, progress=None,
              on_event=None) -> tuple[Outcome, list[dict]]:
    """Run (or resume) a list of planned runs in ``store``; returns the outcome and the table rows.

    Connects to Dask (if asked), opens the folder (:func:`open_folder`: :class:`Refused` if it
    cannot take the study) and unlocks it at the end.
    """
    if opts.retry_failed and study.keep != "full":
        raise Refused(f"--retry-failed: not with keep: {study.keep} (its rows are committed once; re-run a "
                      f"failed run with --full-run RUN_ID, or keep: full)")
    if study.keep != "full":
        recorded = [s for s in specs if '"rerun":true' in s.config and json.loads(s.config)["output"]["rerun"]]
        if recorded:
            raise Refused(f"output.rerun: true (in {len(recorded)} of {len(specs)} runs): a recording is written "
                          f"into a run folder, which keep: {study.keep} does not make; use keep: full (--keep full), "
                          f"or re-run one run in full with --full-run RUN_ID")
    ready = connect(opts)
    try:
        open_folder(store, study.definition_hash, opts.force, study.what)
    except BaseException:
        if ready is not None:
            ready.close()
        raise
    created = (store.info() or {}).get("created_utc") or now_utc()
    state = {"executor": None}
    label_columns = study.label_columns

    def describe(counts, st):
        return info_common(study.kind, study.name, counts, st, state["executor"],
                           {"created_utc": created, "definition_hash": study.definition_hash, **study.extra})

    def row_of(spec, res):
        return {**spec.labels, **base_row(spec, res, store)}

    dataset = None
    if study.keep != "full":
        from .dataset import Dataset, value_kind

        kinds = {c: value_kind([s.labels.get(c) for s in specs]) for c in label_columns}
        n = study.batch_runs or min(256, max(16, len(specs) // 100))
        dataset = Dataset(store.path, label_columns, kinds, keep=study.keep, batch_runs=n)

    def write(rows, counts):
        if dataset is None:
            store.write_table(frame(rows, label_columns))
            store.write_info(describe(counts, "running"))
        else:
            store.write_info({**describe(counts, "running"), **dataset_info(camp)})

    make = make_executor(opts.jobs, opts.dask, opts.dask_files, ready)

    def make_tracked(todo):
        ex = make(todo)
        state["executor"] = ex
        return ex

    camp = Campaign(store, make_tracked, row_of, write, fail_fast=opts.fail_fast, stale_after=opts.stale_after,
                    on_event=on_event, dataset=dataset, retry_failed=opts.retry_failed,
                    lean={"keep": study.keep, "decimate_hz": study.decimate_hz} if dataset is not None else None)
    try:
        store.write_info(describe(camp.counts, "running"))
        if not (store.path / "plan.json").exists():
            write_plan(store, specs, label_columns)
        outcome = camp.run_all(specs, stop=stop, progress=progress)
        final = {"complete": "complete", "interrupted": "interrupted", "fail-fast": "stopped (fail-fast)",
                 "worker-died": "incomplete (a worker died)"}[outcome.state]
        info = describe(outcome.counts, final)
        if dataset is not None:
            info.update(dataset_info(camp))
        if outcome.reason:
            info["stopped_because"] = outcome.reason
        store.write_info(info)
        rows = [camp.rows[k] for k in sorted(camp.rows, key=lambda k: camp.order[k])]
        return outcome, rows
    finally:
        camp.close()
        if ready is not None and not camp.started:
            ready.close()
        store.unlock()


def dataset_info(camp) -> dict:
    """What the description says of a study's dataset: its batches, and the runs to retry."""
    d = camp.dataset
    return {"dataset": {"keep": d.keep, "batches": d.next_batch - 1, "batch_runs": d.batch_runs,
                        "write_s": round(d.write_s, 3)},
            "retry": [{"run_id": k, "message": v} for k, v in camp.retry.items()]}


def kept_of(keep: str, decimate_hz: float) -> dict:
    """What a study keeps, as its definition hash takes it (nothing for full, so that a folder of
    run folders keeps its hash from before keep existed)."""
    return {} if keep == "full" else {"keep": keep, **({"decimate_hz": decimate_hz} if keep == "decimated" else {})}


def definition_hash(kind: str, label_columns: list[str], specs, kept: dict | None = None) -> str:
    """The hash of what a study runs: its kind, columns, and every run's swept values and id in
    order (and what it keeps, when not a run folder each: ``kept``)."""
    import hashlib

    blob = json.dumps([kind, label_columns, [[s.labels, s.run_id] for s in specs]] + ([kept] if kept else []),
                      sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]
