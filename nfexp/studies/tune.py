"""Tuning: Optuna's TPE searches gains and rates that minimise an objective, every trial a real run.

A tuning file (:class:`nfexp.studies.schemas.TuneSpec`) names a base experiment, fixed overrides, the
searched parameters (ranges, linear or log, or choices), the objective (the sum of weight x metric,
minimised) and the constraints (the run ends ok; metrics under bounds): Optuna's TPE sampler gets
them through ``constraints_func`` (a trial is feasible when every value is <= 0).

The Optuna study lives in ``optuna.db`` (SQLite) in the study folder: running the same file again
resumes it (``trials`` is the number of finished trials to reach, so raising it extends a study).
This process asks and tells (so the runs can go to the same executors as sweeps: a local pool or
Dask, ``--jobs`` trials in flight at once); a trial is an ordinary run with its folder
(``runs/<name>/<id>``) and its row in ``summary.parquet`` (the sweep format: one column per
parameter, then ``trial``, ``objective``, ``feasible``, the metrics...).  A trial left running by
a killed process is told failed on resume and its parameters are tried again (a run that had
finished is taken from its folder, never recomputed).  At the end: ``best.yaml`` (the base
experiment with the best feasible trial's values: ready to run) and ``history.md`` /
``history.png`` (the objective per trial and the best so far).
"""
from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path

from ..config.errors import MISSING, ConfigError, ConfigProblem
from .expand import set_item
from .plan import Base, Blame, Note, RunSpec, check_overlaps, line_of, loop_mode, parse_set_key, read_spec, run_id
from .schemas import MAX_RUNS, TuneSpec


@dataclass
class Tuning:
    name: str
    description: str
    base: Base
    fixed: list[str]
    spec: TuneSpec
    source: str
    base_values: dict            # column -> the base experiment's value (for the first trial)
    base_id: str = ""            # the run id of the base with the fixed overrides (this nfexp's resolution)

    @property
    def columns(self) -> list[str]:
        return [p.column for p in self.spec.params]

    def definition(self) -> dict:
        from .runner import kept_of

        d = self.spec.model_dump(mode="json")
        for k in ("trials", "keep", "decimate_hz", "batch_runs"):
            d.pop(k)
        kept = kept_of(self.spec.keep, self.spec.decimate_hz)      # (nothing for full: its hash as before keep)
        return {"source": self.source, "base_source": self.base.source, "base_text": self.base.text,
                "set": list(self.fixed), "spec": d, "base_run_id": self.base_id, **({"kept": kept} if kept else {})}

    def definition_hash(self) -> str:
        """The hash of what the study searches; it includes the base run's id, so a study made by an
        nfexp that resolves configs differently (its trials' ids would not be found) is refused.

        Keyed on content, not on where the files are: the tuning file's and the base's paths as
        typed (relative or absolute, before or after a move) are left out (the base's text is in)."""
        d = {k: v for k, v in self.definition().items() if k not in ("source", "base_source")}
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]

    def path_hash(self) -> str:
        """The hash nfexp gave the definition before it was keyed on content (with the paths as
        typed): a folder made then, with the same paths, is resumed, not refused."""
        return hashlib.sha256(json.dumps(self.definition(), sort_keys=True).encode()).hexdigest()[:16]


def _lookup(d, path: str):
    import re

    cur = d
    for tok in re.findall(r"[A-Za-z_][A-Za-z0-9_]*|[0-9]+", path):
        try:
            cur = cur[int(tok)] if tok.isdigit() else cur[tok]
        except (KeyError, IndexError, TypeError):
            return None
    return cur


def load_tune(path: Path, extra_sets: list[str] | None = None, trials: int | None = None) -> Tuning:
    """A tuning file, checked: the base with the fixed overrides, and each parameter at both ends
    of its range (or at each choice) on that base (``ConfigError`` with every problem)."""
    path = Path(path)
    src = str(path)
    r = read_spec(path, TuneSpec, src)
    if r.problems:
        raise ConfigError(r.problems)
    spec: TuneSpec = r.spec
    if trials is not None:
        if not 1 <= trials <= MAX_RUNS:
            raise ConfigError([Note("--trials", f"from 1 to {MAX_RUNS:,} (the study file's bound)", trials)])
        spec = spec.model_copy(update={"trials": trials})
    base_path = path.parent / spec.base if not Path(spec.base).is_absolute() else Path(spec.base)
    try:
        base = Base.read(base_path, str(base_path))
    except ConfigError as err:
        raise ConfigError([ConfigProblem("base", spec.base, p.reason, line_of(r.lines, ("base",)), src)
                           for p in err.problems]) from None
    return _checked(spec, base, r.lines, src, extra_sets, spec.name or path.stem)


#: the quick form's distributions: -p PATH=uniform(a,b) | loguniform(a,b) | int(a,b) | choice(a,b,...)
QUICK_FORMS = "uniform(a,b), loguniform(a,b), int(a,b) or choice(a,b,...)"


def quick_params(items: list[str]) -> tuple[list[dict], list[ConfigProblem]]:
    """``-p PATH=FORM`` items as tuning parameters (:data:`QUICK_FORMS`)."""
    import re

    from ..config.yamlread import parse_value
    from .schemas import PATH_RE, split_values

    out, problems = [], []
    for item in items:
        src = f"-p {item}"
        key, _, raw = (s.strip() for s in item.partition("="))
        m = re.fullmatch(r"(uniform|loguniform|int|choice)\s*\((.*)\)", raw)
        if not _ or not re.fullmatch(PATH_RE, key) or m is None:
            problems.append(ConfigProblem(key or item, raw or MISSING, f"expected PATH=FORM with FORM one of {QUICK_FORMS}",
                                          source=src))
            continue
        form, args = m.group(1), [parse_value(a) for a in split_values(m.group(2))]
        if form == "choice":
            if not args:
                problems.append(ConfigProblem(key, raw, "choice(...) needs at least one value", source=src))
                continue
            out.append({"path": key, "choices": args})
            continue
        if len(args) != 2 or not all(isinstance(a, (int, float)) and not isinstance(a, bool) for a in args):
            problems.append(ConfigProblem(key, raw, f"{form}(a, b) takes two numbers", source=src))
            continue
        out.append({"path": key, "low": float(args[0]), "high": float(args[1]),
                    "scale": "log" if form == "loguniform" else "uniform", "integer": form == "int"})
    return out, problems


def load_quick_tune(base_file: Path, items: list[str], extra_sets: list[str] | None = None,
                    trials: int | None = None) -> Tuning:
    """The quick form: a base experiment and ``-p PATH=FORM`` parameters, the default objective
    (force error RMS) and constraints (the run ends ok); checked as a tuning file is."""
    from pydantic import ValidationError

    from ..config.loader import problems_from_validation

    params, problems = quick_params(items)
    base = Base.read_after(base_file, problems)
    if not params:
        raise ConfigError([Note(str(base_file), f"no parameters: give -p PATH=FORM ({QUICK_FORMS}), or a tuning file")])
    data = {"base": str(base_file), "params": params, **({"trials": trials} if trials is not None else {})}
    try:
        spec = TuneSpec.model_validate(data)
    except ValidationError as err:
        raise ConfigError([ConfigProblem(p.path, p.value, p.reason, None, f"-p {items[int(p.path.split('[')[1].split(']')[0])]}"
                                         if p.path.startswith("params[") else "-p")
                           for p in problems_from_validation(err, data, {}, "-p", {})]) from None
    digest = hashlib.sha256(json.dumps([data["params"], extra_sets or []], sort_keys=True).encode()).hexdigest()[:8]
    exp0, _ = base.prepare(list(extra_sets or []), {})
    return _checked(spec, base, {}, "-p", extra_sets, f"{exp0.name}-tune-{digest}",
                    [f"-p {i}" for i in items])


def _checked(spec: TuneSpec, base: Base, lines: dict, src: str, extra_sets, name: str,
             param_srcs: list[str] | None = None) -> Tuning:
    """The tuning of a validated spec, checked: the base with the fixed overrides, and each
    parameter at both ends of its range (or at each choice) on that base."""
    r_lines = lines
    psrc = (lambda i: param_srcs[i]) if param_srcs else (lambda i: src)
    fixed = list(spec.set) + list(extra_sets or [])
    blames = {parse_set_key(s): Blame(src, line_of(r_lines, ("set", i)), f"set[{i}]") for i, s in enumerate(spec.set)}
    targets = [(parse_set_key(s), src, line_of(r_lines, ("set", i)), f"set[{i}]") for i, s in enumerate(spec.set)]
    targets += [(parse_set_key(s), f"--set {parse_set_key(s)}", None, "--set") for s in extra_sets or []]
    for i, p in enumerate(spec.params):
        targets += [(q, psrc(i), line_of(r_lines, ("params", i)), f"params[{i}]") for q in p.paths]
    problems = check_overlaps(targets)
    names = [p.column for p in spec.params]
    for i, n in enumerate(names):
        if n in names[:i]:
            problems.append(ConfigProblem(f"params[{i}]", n, "the column name is used twice: give one a name",
                                          line_of(r_lines, ("params", i)), psrc(i)))
    if problems:
        raise ConfigError(problems)
    exp0, _ = base.prepare(fixed, blames)
    d0 = exp0.model_dump(mode="json")
    problems += _never_defined(spec, exp0, src, r_lines)
    for i, p in enumerate(spec.params):
        b = Blame(psrc(i), line_of(r_lines, ("params", i)), f"params[{i}]")
        ends = p.choices if p.choices is not None else (
            [math.ceil(p.low), math.floor(p.high)] if p.integer else [p.low, p.high])
        for v in ends:
            sets = fixed + [set_item(q, v) for q in p.paths]
            try:
                base.prepare(sets, {**blames, **{q: b for q in p.paths}})
            except ConfigError as err:
                problems += err.problems
    if problems:
        raise ConfigError(list({str(p): p for p in problems}.values()))
    base_values = {p.column: _lookup(d0, p.paths[0]) for p in spec.params}
    return Tuning(name, spec.description, base, fixed, spec, src, base_values, run_id(exp0))


def _never_defined(spec: TuneSpec, exp0, src: str, lines: dict) -> list:
    """Objective or limit metrics that no trial can have: the force error when the base's
    ``metrics.force_from`` is after its ``t_end`` (no sample in the force window), unless a
    parameter moves one of them."""
    searched = {q for p in spec.params for q in p.paths}
    if searched & {"simulation.t_end", "metrics.force_from"}:
        return []
    t_end, force_from = exp0.simulation.t_end, exp0.metrics.force_from
    if force_from <= t_end + 1e-12:
        return []
    out = []
    for sec, d in (("objective", spec.objective), ("limits", spec.limits)):
        for m in d:
            if m.startswith("force_err"):
                out.append(ConfigProblem(f"{sec}.{m}", MISSING, f"never defined: metrics.force_from = {force_from:g} s "
                                         f"is after simulation.t_end = {t_end:g} s, so no trial has a force error "
                                         f"(lower force_from or raise t_end)", line_of(lines, (sec, m)) or
                                         line_of(lines, (sec,)), src))
    return out


#: what Optuna is told for a finished run whose metrics cannot give the objective (it is infeasible too)
PENALTY = 1e12


def objective_of(spec: TuneSpec, status: str, metrics: dict) -> tuple[float | None, list[float]]:
    """(objective, constraint values <= 0 when met) of a finished run; objective None if a metric
    it needs is missing (the run failed before computing it)."""
    vals = []
    for m, w in spec.objective.items():
        v = metrics.get(m)
        if v is None or not math.isfinite(float(v)):
            return None, [1.0]
        vals.append(w * float(v))
    cons = []
    if spec.require_ok:
        cons.append(0.0 if status == "ok" else 1.0)
    for m, bound in spec.limits.items():
        v = metrics.get(m)
        cons.append(float(v) - bound if v is not None and math.isfinite(float(v)) else math.inf)
    return float(sum(vals)), cons


def _in_range(p, v) -> bool:
    if p.choices is not None:
        return v in p.choices
    try:
        x = float(v)
    except (TypeError, ValueError):
        return False
    return p.low <= x <= p.high and (not p.integer or x == int(x))


def _encode(v):
    return v if v is None or isinstance(v, (bool, int, float, str)) else json.dumps(v)


def _suggest(trial, p):
    if p.choices is not None:
        raw = [_encode(c) for c in p.choices]
        got = trial.suggest_categorical(p.column, raw)
        return p.choices[raw.index(got)]
    if p.integer:
        return trial.suggest_int(p.column, math.ceil(p.low), math.floor(p.high), log=p.scale == "log")
    return trial.suggest_float(p.column, p.low, p.high, log=p.scale == "log")


def run_tune(tn: Tuning, folder: Path, opts, stop=None, progress=None, on_event=None):
    """Run (or resume) the tuning study in ``folder``; returns (outcome, rows, best row or None)."""
    import os

    import optuna

    from .campaign import Campaign, Outcome, info_common
    from .executors import WorkerDied, make_executor
    from .frames import base_row, frame
    from .runner import Refused, connect, dataset_info, open_folder
    from .store import FINISHED, StudyFolder, now_utc

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    store = StudyFolder(folder, "tune")
    dh = tn.definition_hash()
    base_exp, _ = tn.base.prepare(tn.fixed, {})
    if tn.spec.keep != "full" and base_exp.output.rerun:       # (before the folder is touched)
        raise Refused(f"output.rerun: true: a recording is written into a run folder, which keep: {tn.spec.keep} "
                      f"does not make; use keep: full (--keep full)")
    ready = connect(opts)
    try:
        open_folder(store, dh, opts.force, "tuning study", also=(tn.path_hash(),))
    except BaseException:
        if ready is not None:
            ready.close()
        raise
    created = (store.info() or {}).get("created_utc") or now_utc()
    spec = tn.spec
    columns = tn.columns
    ex_box: dict = {"ex": None}

    def describe(counts, st, best=None):
        axes = [{"name": p.column, "paths": p.paths, "type": "tune",
                 **({"choices": p.choices} if p.choices is not None else
                    {"low": p.low, "high": p.high, "scale": p.scale, "integer": p.integer})} for p in spec.params]
        return info_common("tune", tn.name, counts, st, ex_box["ex"], {
            "created_utc": created, "definition_hash": dh, "description": tn.description, "axes": axes,
            "rank": "objective", "objective": spec.objective, "limits": spec.limits, "require_ok": spec.require_ok,
            "trials": spec.trials, "definition": tn.definition(), "best": best})

    def row_of(rs, res):
        obj, cons = objective_of(spec, res.get("status"), res.get("metrics") or {})
        return {**rs.labels, "trial": rs.index, "objective": obj,
                "feasible": obj is not None and all(c <= 0 for c in cons), **base_row(rs, res, store)}

    def write(rows, counts):
        store.write_table(frame(rows, columns))            # (with a dataset: after its batch is committed)
        store.write_info({**describe(counts, "running"), **(dataset_info(camp) if dataset is not None else {})})

    dataset = _trial_dataset(tn, store)
    warm_spec = RunSpec(-1, {}, [], run_id(base_exp), base_exp.name, base_exp.seed, base_exp.model_dump_json(),
                        loop_mode(base_exp))
    make = make_executor(opts.jobs, opts.dask, opts.dask_files, ready)
    want = max(1, min(opts.jobs or os.cpu_count() or 1, spec.trials))

    def make_tracked(_specs):
        ex_box["ex"] = make([warm_spec] * want)
        return ex_box["ex"]

    def row_of_committed(rs, row):                      # a trial whose run is in the dataset already
        return row_of(rs, {**row, "metrics": row})

    camp = Campaign(store, make_tracked, row_of, write, stale_after=opts.stale_after, on_event=on_event,
                    key_of=lambda rs: rs.index, dataset=dataset, row_of_committed=row_of_committed,
                    lean={"keep": spec.keep, "decimate_hz": spec.decimate_hz} if dataset is not None else None)
    try:
        jobs = camp.ex.jobs          # the pool is forked before the SQLite connection exists
        storage = f"sqlite:///{(Path(folder) / 'optuna.db').resolve()}"
        study = optuna.create_study(storage=storage, study_name=tn.name, direction="minimize", load_if_exists=True)
        # seeded by the spec's seed and the trials so far: a resumed session does not replay the first's draws
        study.sampler = optuna.samplers.TPESampler(seed=spec.seed + len(study.trials),
                                                   n_startup_trials=spec.startup_trials)
        TS = optuna.trial.TrialState

        def spec_of(number: int, labels: dict) -> tuple[RunSpec, str | None]:
            sets = [set_item(q, labels[p.column]) for p in spec.params for q in p.paths]
            try:
                exp, _ = tn.base.prepare(tn.fixed + sets, {})
            except ConfigError as err:
                return RunSpec(number, labels, sets, "", base_exp.name, base_exp.seed, ""), \
                    "; ".join(str(p) for p in err.problems)
            return RunSpec(number, labels, sets, run_id(exp), exp.name, exp.seed, exp.model_dump_json(),
                           loop_mode(exp)), None

        asked: dict = {}                              # trial number -> optuna Trial (this session's)

        def tell(rs: RunSpec, res: dict) -> None:
            obj, cons = objective_of(spec, res.get("status"), res.get("metrics") or {})
            t = asked.pop(rs.index)
            for i, c in enumerate(cons):
                t.set_constraint(f"c{i}", c if math.isfinite(c) else 1e300)
            t.set_user_attr("status", res.get("status"))
            # a finished run is always told a value (TPE learns from it): without the metrics the
            # objective needs, the penalty, and the trial is infeasible anyway
            study.tell(t, obj if obj is not None else PENALTY)

        def retry(number: int, labels: dict) -> None:
            study.tell(number, state=TS.FAIL)
            study.enqueue_trial({k: _encode(v) for k, v in labels.items()}, user_attrs={"retry_of": number})

        def decoded(t) -> dict | None:
            if any(p.column not in t.params for p in spec.params):
                return None
            return {p.column: (p.choices[[_encode(c) for c in p.choices].index(t.params[p.column])]
                               if p.choices is not None else t.params[p.column]) for p in spec.params}

        def from_folder(rs: RunSpec) -> dict | None:
            """A finished run's result, from its folder (recorded as this trial's row)."""
            if camp.lookup(rs) != "finished":
                return None
            row = camp.rows[rs.index]
            return {"status": row["status"], "metrics": row}

        # what earlier sessions left: trials whose run finished (rows from their folders), trials
        # left running by a killed process (finished since: told now; else told failed and retried)
        n_done = 0
        camp.counts.total = spec.trials
        told: set[int] = set()                        # trials Optuna knows the value of, whose run is redone
        redo: list[RunSpec] = []
        for t in study.get_trials(deepcopy=False):
            labels = decoded(t)
            st = t.user_attrs.get("status")
            if labels is None:
                if t.state == TS.RUNNING:
                    study.tell(t.number, state=TS.FAIL)
                continue
            rs, why = spec_of(t.number, labels)
            if why is not None:
                if t.state == TS.RUNNING:
                    study.tell(t.number, state=TS.FAIL)
                camp.record(rs, {"status": "failed", "message": why, "metrics": {}})
                n_done += 1
                continue
            if t.state in (TS.COMPLETE, TS.FAIL) and st in FINISHED:
                if from_folder(rs) is not None:
                    n_done += 1
                elif dataset is not None and t.state == TS.COMPLETE:
                    # told, but killed before its run's batch was committed: the run is made again
                    # (the same numbers) for the trial's row; Optuna is not told twice
                    told.add(t.number)
                    redo.append(rs)
            elif t.state == TS.RUNNING:          # its run is redone, or taken from its folder if it finished
                retry(t.number, labels)
        if not study.trials and spec.start_from_base and all(_in_range(p, tn.base_values[p.column]) for p in spec.params):
            study.enqueue_trial({p.column: _encode(tn.base_values[p.column]) for p in spec.params},
                                user_attrs={"base": True})
        camp.flush(force=True)
        outcome = Outcome("complete")
        running: dict[str, list[RunSpec]] = {}        # run id -> the trials waiting for it
        for rs in redo:
            if rs.run_id not in running:
                camp.submit(rs)
            running.setdefault(rs.run_id, []).append(rs)
        try:
            while True:
                why = stop() if stop is not None else None
                if why:
                    camp.stop(why)
                    outcome = Outcome("interrupted", why)
                    break
                while n_done + sum(len(v) for v in running.values()) < spec.trials and len(camp.inflight) < jobs:
                    t = study.ask()
                    asked[t.number] = t
                    labels = {p.column: _suggest(t, p) for p in spec.params}
                    rs, why = spec_of(t.number, labels)
                    if why is not None:                # a combination the config refuses: a failed trial
                        t.set_user_attr("status", "failed")
                        t.set_user_attr("message", why[:1000])
                        study.tell(asked.pop(t.number), state=TS.FAIL)
                        camp.record(rs, {"status": "failed", "message": why, "metrics": {}})
                        n_done += 1
                        continue
                    t.set_user_attr("run_id", rs.run_id)
                    if rs.run_id in running:           # the same config is running for another trial
                        running[rs.run_id].append(rs)
                        continue
                    where = camp.lookup(rs)
                    if where == "finished":            # run before (by another trial): not recomputed
                        row = camp.rows[rs.index]
                        tell(rs, {"status": row["status"], "metrics": row})
                        n_done += 1
                        continue
                    running[rs.run_id] = [rs]
                    if where == "todo":                # (else another process runs it: watched)
                        camp.submit(rs)
                if not camp.inflight and not camp.watch:
                    break
                for rs, res in camp.poll(0.2):
                    for trs in running.pop(rs.run_id, [rs]):
                        if res.get("status") in FINISHED:
                            if trs is not rs:
                                camp.record(trs, res)
                            if trs.index in told:
                                told.discard(trs.index)
                            else:
                                tell(trs, res)
                            n_done += 1
                        elif trs.index not in told:     # interrupted: tried again next time
                            asked.pop(trs.index, None)
                            retry(trs.index, trs.labels)
                camp.counts.total = spec.trials
                if progress is not None:
                    progress(camp.counts)
        except WorkerDied as ex:
            outcome = Outcome("worker-died", str(ex))
        camp.flush(force=True)
        rows = [camp.rows[k] for k in sorted(camp.rows, key=lambda k: camp.order[k])]
        best = best_row(rows)
        outcome.counts = camp.counts
        final = {"complete": "complete", "interrupted": "interrupted", "worker-died": "incomplete (a worker died)"}[outcome.state]
        store.write_info({**describe(camp.counts, final, _best_info(best)),
                          **(dataset_info(camp) if dataset is not None else {})})
        write_outputs(tn, store, rows, best)
        return outcome, rows, best
    finally:
        camp.close()
        store.unlock()


def _trial_dataset(tn: Tuning, store):
    """The dataset of a tuning study that keeps no run folders (``keep: summary | decimated``), or None.

    Its summary has one row per *run* (the run id, the tuned values of the first trial that made it,
    the metrics), written once even when several trials ask for the same config; the study's table
    (``summary.parquet``) stays one row per trial, each naming its run by ``run_id``, rewritten after
    every committed batch (so a trial never names a run that is not committed)."""
    from .dataset import Dataset

    spec = tn.spec
    if spec.keep == "full":
        return None
    kinds = {p.column: ("int" if p.integer else "float") if p.choices is None else _choice_kind(p.choices)
             for p in spec.params}
    n = spec.batch_runs or min(256, max(16, spec.trials // 100))
    return Dataset(store.path, tn.columns, kinds, keep=spec.keep, batch_runs=n)


def _choice_kind(choices: list) -> str:
    from .dataset import value_kind

    return value_kind(list(choices))


def best_row(rows: list[dict]) -> dict | None:
    """The feasible trial with the lowest objective (the first such trial on a tie)."""
    feas = [r for r in rows if r.get("feasible") and r.get("objective") is not None]
    return min(feas, key=lambda r: (r["objective"], r["trial"])) if feas else None


def _best_info(best):
    if best is None:
        return None
    return {k: best[k] for k in ("trial", "objective", "run_id", "run_dir") if k in best}


def write_outputs(tn: Tuning, store, rows: list[dict], best: dict | None) -> None:
    """best.yaml, history.md and history.png."""
    from ..runs.files import write_text

    if best is not None:
        write_text(store.path / "best.yaml", best_yaml(tn, best))
    write_text(store.path / "history.md", history_markdown(tn, rows))
    if rows:
        try:
            history_figure(tn, rows, store.path / "history.png")
        except Exception:  # noqa: BLE001 - a figure that cannot be drawn never fails the study
            pass


def best_yaml(tn: Tuning, best: dict) -> str:
    """The base experiment with the best trial's values, as a ready experiment file."""
    from ..config.loader import dump_yaml, read_experiment

    sets = tn.fixed + [set_item(q, best[p.column]) for p in tn.spec.params for q in p.paths]
    r = read_experiment(text=tn.base.text, sets=sets + [f"name={json.dumps(tn.name + '-best')}"])
    exp = r.experiment
    desc = (f"Best trial ({best['trial']}) of the tuning study {tn.name}: objective = {best['objective']:.6g} "
            f"({' + '.join(f'{w:g} x {m}' for m, w in tn.spec.objective.items())}); from {tn.base.source} with "
            + ", ".join(f"{p.column} = {best[p.column]!r}" for p in tn.spec.params) + ".")
    exp = exp.model_copy(update={"description": desc})
    head = (f"# nfexp tune {tn.source}: best feasible trial {best['trial']}, run {best['run_id']}\n"
            f"# ({best.get('run_dir', '')}); run it with: nfexp run best.yaml\n")
    return head + dump_yaml(exp)


def history_markdown(tn: Tuning, rows: list[dict]) -> str:
    from .tables import fmt, markdown_table

    header = ["trial"] + tn.columns + ["objective", "feasible", "best so far", "status"]
    body, best = [], math.inf
    for r in sorted(rows, key=lambda r: r["trial"]):
        if r.get("feasible") and r.get("objective") is not None:
            best = min(best, r["objective"])
        body.append([str(r["trial"])] + [fmt(r.get(c)) for c in tn.columns] +
                    [fmt(r.get("objective")), "yes" if r.get("feasible") else "no",
                     fmt(best if math.isfinite(best) else None), str(r.get("status"))])
    return f"# {tn.name}: optimisation history\n\n" + markdown_table(header, body)


def history_figure(tn: Tuning, rows: list[dict], path: Path) -> Path:
    """The objective of every trial (feasible: dots, infeasible: crosses) and the best so far
    (the figure of ``nfexp plot`` on the study folder: :func:`nfexp.review.figures.history_figure`)."""
    from ..review.figures import history_figure as draw, objective_text, paper_style

    rs = sorted(rows, key=lambda r: r["trial"])
    with paper_style() as plt:
        fig = draw(plt, [r["trial"] for r in rs], [math.nan if r.get("objective") is None else r["objective"] for r in rs],
                   [bool(r.get("feasible")) for r in rs], f"{tn.name}: objective = {objective_text(tn.spec.objective)}")
        fig.savefig(path)
        plt.close(fig)
    return path
