"""A small mutation-testing runner: apply each listed one-line mutant to a copy of the tree, run
only the tests aimed at it, and print the kill rate.

    python benchmarks/mutants.py                 # every mutant
    python benchmarks/mutants.py -k pack dq2     # those whose id contains one of the words
    python benchmarks/mutants.py --list

A mutant is (id, file, original text, mutated text, tests, jit): the original must occur exactly
once in the file (so a mutant that no longer applies is reported, not silently skipped).  Each
mutant runs in its own temporary copy of the tracked files (``git ls-files``) with
``PYTHONPATH`` set to it, so the tests import the mutated package and build the FMUs from the
mutated ``fmu/`` sources; ``jit=False`` runs it with ``NFEXP_JIT=0`` (no numba compile: the
tests of single functions); the others copy this tree's numba cache, which the mutated kernel
hash invalidates (nfexp.jit), so a mutant in a kernel recompiles.  First the tests are run on the
unmutated copy: a test that fails there would "kill" every mutant.

The list holds the 20 mutants that survived the whole suite (issue 13 §5) and those the
differential test (tests/test_differential.py) was written for.
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
M = "tests/test_mutants.py::"
D = "tests/test_differential.py::"


@dataclass(frozen=True)
class Mutant:
    id: str
    file: str
    original: str
    mutated: str
    tests: tuple[str, ...]
    jit: bool = True


MUTANTS = [
    # --- issue 13 §5: the 20 survivors
    Mutant("plant-rk4-stage3-td", "nfexp/models/plant.py",
           "plant_derivative(xs, u1, u2, td[1, 0], td[1, 1], P, a, k3)",
           "plant_derivative(xs, u1, u2, td[2, 0], td[2, 1], P, a, k3)",
           (M + "test_rk4_is_fourth_order_under_time_varying_disturbance_torques",), jit=False),
    Mutant("noise-interpolation", "nfexp/models/disturbances.py",
           "val = amp * ((1.0 - fr) * NOISE[row, k] + fr * NOISE[row, k + 1])", "val = amp * NOISE[row, k]",
           (M + "test_noise_between_grid_points_is_linearly_interpolated",), jit=False),
    Mutant("noise-burn-in", "nfexp/models/disturbances.py", "self._burn_in(n_tail)", "self._burn_in(1)",
           (M + "test_band_limited_noise_is_stationary_from_its_first_sample",), jit=False),
    Mutant("sine-force-origin", "nfexp/models/reference.py",
           "math.sin(2.0 * math.pi * P[PC.force_frequency] * (t - P[PC.force_t_start]))",
           "math.sin(2.0 * math.pi * P[PC.force_frequency] * t)",
           (M + "test_sine_force_phase_origin_is_force_t_start",), jit=False),
    Mutant("loops-dq2-speed", "nfexp/sim/loops.py",
           "if abs(xp[2]) > LIM[LM.speed] or abs(xp[3]) > LIM[LM.speed]:", "if abs(xp[2]) > LIM[LM.speed]:",
           (M + "test_python_loop_stops_on_joint_2_speed_alone",), jit=False),
    Mutant("plant-c-dq2-speed", "fmu/plant.c",
           "if (fabs(m->xp[2]) > m->LIM[LM_speed] || fabs(m->xp[3]) > m->LIM[LM_speed]) {",
           "if (fabs(m->xp[2]) > m->LIM[LM_speed]) {",
           (M + "test_plant_fmu_stops_on_joint_2_speed_alone",)),
    Mutant("loops-multirate-T", "nfexp/sim/loops.py", "                z[i] += T * dz[i]", "                z[i] += dt * dz[i]",
           (M + "test_multi_rate_cosim_equals_sampled_run_with_controller_dt_4_dt",)),
    Mutant("pack-segment-sort", "nfexp/prepare/pack.py", "key=lambda z: (z[0], z[1]))", "key=lambda z: (z[1],))",
           (M + "test_plant_segments_are_in_time_order_whatever_the_list_order",), jit=False),
    Mutant("pack-noise-key", "nfexp/prepare/pack.py", "return [exp.seed, kind, target] +", "return [exp.seed, kind] +",
           (M + "test_noise_streams_of_two_joints_differ",), jit=False),
    Mutant("pack-ctrl-every-round", "nfexp/prepare/pack.py", "ctrl_every = max(1, int(round(cdt / sim.dt)))",
           "ctrl_every = max(1, int(cdt / sim.dt))",
           (M + "test_controller_every_rounds_a_period_that_is_not_exact_in_binary",), jit=False),
    Mutant("metrics-force-rms-normaliser", "nfexp/runs/metrics.py", "d_rms = rms(self.f_d_sq, self.f_n)",
           "d_rms = self.f_d_max", (M + "test_force_metrics_normalise_by_rms_and_max_of_a_varying_lam_d",), jit=False),
    Mutant("metrics-force-max-normaliser", "nfexp/runs/metrics.py",
           'm["force_err_max_pct"] = 100.0 * self.f_err_max / self.f_d_max',
           'm["force_err_max_pct"] = 100.0 * self.f_err_max / d_rms',
           (M + "test_force_metrics_normalise_by_rms_and_max_of_a_varying_lam_d",), jit=False),
    Mutant("plan-run-id-length", "nfexp/studies/plan.py", "return hashlib.sha256(blob.encode()).hexdigest()[:16]",
           "return hashlib.sha256(blob.encode()).hexdigest()[:12]", (M + "test_run_id_is_16_hex_digits",), jit=False),
    Mutant("store-pid-reuse", "nfexp/studies/store.py", "if start is not None and start > t + 2.0:",
           "if start is not None and start > t + 2.0e9:",
           (M + "test_a_pid_started_after_the_run_is_another_process",), jit=False),
    Mutant("store-stale-age", "nfexp/studies/store.py",
           'return "live" if time.time() - t0 < stale_after else "stale"',
           'return "live" if time.time() - t0 < 100.0 * stale_after else "stale"',
           (M + "test_a_run_of_another_host_is_stale_after_stale_after",), jit=False),
    Mutant("store-last-finished", "nfexp/studies/store.py", "return (done[-1] if done else None), states",
           "return (done[0] if done else None), states",
           (M + "test_the_last_finished_attempt_is_the_one_taken",), jit=False),
    Mutant("controller-c-weight-check", "fmu/controller.c", "if (m->y[CO_W_norm] > m->LIM[LM_weights]) {", "if (0) {",
           (M + "test_controller_fmu_stops_on_the_weight_norm",)),
    Mutant("plant-c-substep-time", "fmu/plant.c", "        double ti = t + i * dt;", "        double ti = t;",
           (M + "test_plant_fmu_substeps_see_a_payload_inside_a_communication_step",)),
    Mutant("schema-accel-fraction-le", "nfexp/config/schema.py", 'F(0.25, "", gt=0, le=0.5,', 'F(0.25, "", gt=0,',
           (M + "test_schema_bounds_are_enforced",), jit=False),
    Mutant("schema-n-le", "nfexp/config/schema.py", 'n: int = F(3, "", ge=1, le=15,', 'n: int = F(3, "", ge=1,',
           (M + "test_schema_bounds_are_enforced",), jit=False),
    Mutant("schema-controller-dt-multiple", "nfexp/config/schema.py",
           "if m < 1 - 1e-9 or abs(m - round(m)) > 1e-6:", "if m < 1 - 1e-9:",
           (M + "test_schema_bounds_are_enforced",), jit=False),
    # --- issue 13 §1: what the differential test is for
    Mutant("c-force-law-guard", "fmu/controller.c",
           "P[PC_kappa_F] = (gam != 0.0 && k_D > 0.0) ? gam * (1.0 + P[PC_K_F]) / k_D : 0.0;",
           "P[PC_kappa_F] = (gam != 0.0) ? gam * (1.0 + P[PC_K_F]) / k_D : 0.0;",
           (D + "test_c_controller_functions_equal_python_bit_for_bit", D + "test_cosim_equals_sampled_run_bit_for_bit")),
    Mutant("c-force-law-order", "fmu/controller.c", "y[CO_E2] = s - k * J2;", "y[CO_E2] = s - k * J1;",
           (D + "test_c_controller_functions_equal_python_bit_for_bit",)),
    Mutant("c-robust-term-sign", "fmu/controller.c", "double ur2 = -gain * s;", "double ur2 = gain * s;",
           (D + "test_c_controller_functions_equal_python_bit_for_bit",)),
    Mutant("c-adapt-c-switch", "fmu/controller.c", "fc = P[PC_F_c] * P[PC_adapt_c];", "fc = P[PC_F_c];",
           (D + "test_c_controller_functions_equal_python_bit_for_bit",)),
    Mutant("c-plant-baumgarte", "fmu/plant.c", "c = -Jdq - 2.0 * al * (J1 * dq1 + J2 * dq2) - be * be * h;",
           "c = -Jdq - 2.0 * al * (J1 * dq1 + J2 * dq2) - be * h;",
           (D + "test_c_plant_functions_equal_python_bit_for_bit",)),
    Mutant("c-plant-feedthrough-D", "fmu/plant.c", "K2 = J2 + D2;", "K2 = J2 + D1;",
           (D + "test_c_plant_functions_equal_python_bit_for_bit",)),
    # the RK4 step at an event: a piece's stages on the side of its end (the smearing this fixed)
    Mutant("event-piece-side", "nfexp/models/disturbances.py", "return e, h, s + 0.5 * h, e == t1",
           "return e, h, s + h, e == t1", ("tests/test_integrators.py::test_rk4_keeps_fourth_order_across_events",)),
    Mutant("c-plant-event-piece-side", "fmu/plant.c", "tb = s + 0.5 * h;", "tb = s + h;",
           (D + "test_c_plant_functions_equal_python_bit_for_bit",)),
    Mutant("c-plant-segment-time", "fmu/plant.c", "if (t >= SEG[i * SEGC_N])", "if (t > SEG[i * SEGC_N])",
           (D + "test_c_plant_functions_equal_python_bit_for_bit",)),
    # (not "tl <= T + dw" -> "tl < T + dw" in path_ref: equivalent, the return move starts with
    # p(0) = p'(0) = p''(0) = 0, so both branches give phi1, 0, 0 at that instant; measured: survives)
    Mutant("c-path-period", "fmu/controller.c", "double period = 2.0 * (T + dw);", "double period = 2.0 * T + dw;",
           (D + "test_c_controller_functions_equal_python_bit_for_bit",)),
]


def tracked_files() -> list[str]:
    out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    return [p for p in out.splitlines() if not p.startswith("results/")]


def copy_tree(dest: Path, files: list[str]) -> None:
    for rel in files:
        src = ROOT / rel
        if src.is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)
    for cache in (ROOT / "nfexp").rglob("__pycache__"):      # numba's cache (stamped by a source hash)
        shutil.copytree(cache, dest / cache.relative_to(ROOT), dirs_exist_ok=True)


def run_tests(tree: Path, tests, jit: bool, timeout: float) -> tuple[int, float, str]:
    env = dict(os.environ, PYTHONPATH=str(tree), NFEXP_DIFF_NO_SHRINK="1")
    if not jit:
        env["NFEXP_JIT"] = "0"
    t0 = time.perf_counter()
    try:
        p = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-rf", "-p", "no:cacheprovider", *tests],
                           cwd=tree, env=env, capture_output=True, text=True, timeout=timeout)
        lines = (p.stdout + p.stderr).strip().splitlines()
        tail = [ln[:160] for ln in lines if ln.startswith(("FAILED", "ERROR"))][:1] or lines[-1:]
        rc = p.returncode
    except subprocess.TimeoutExpired:
        rc, tail = -1, ["timeout"]
    return rc, time.perf_counter() - t0, " ".join(tail)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-k", nargs="*", default=None, help="only mutants whose id contains one of these words")
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    ap.add_argument("--timeout", type=float, default=600.0, help="seconds per test run")
    a = ap.parse_args(argv)
    chosen = [m for m in MUTANTS if not a.k or any(w in m.id for w in a.k)]
    if a.list:
        for m in chosen:
            print(f"{m.id:34s} {m.file}: {m.original!r} -> {m.mutated!r}")
        return 0
    files = tracked_files()
    bad = []
    for m in chosen:
        n = (ROOT / m.file).read_text().count(m.original)
        if n != 1:
            bad.append(f"{m.id}: the original occurs {n} times in {m.file}")
    if bad:
        print("\n".join(bad))
        return 2
    with tempfile.TemporaryDirectory(prefix="nfexp-mutants-") as tmp:
        base = Path(tmp) / "base"
        copy_tree(base, files)
        tests = sorted({t for m in chosen for t in m.tests})
        rc, wall, tail = run_tests(base, tests, True, a.timeout * 2)
        print(f"unmutated tree: {len(tests)} tests, rc {rc} ({wall:.0f} s) {tail}")
        if rc != 0:
            print("the tests fail on the unmutated tree: fix that first")
            return 1
        killed = 0
        for m in chosen:
            tree = Path(tmp) / m.id
            shutil.copytree(base, tree, symlinks=True)
            p = tree / m.file
            p.write_text(p.read_text().replace(m.original, m.mutated))
            rc, wall, tail = run_tests(tree, m.tests, m.jit, a.timeout)
            dead = rc not in (0, 5)
            killed += dead
            print(f"{'killed ' if dead else 'SURVIVED'} {m.id:34s} rc {rc:3d} {wall:6.1f} s  {tail}", flush=True)
            shutil.rmtree(tree, ignore_errors=True)
    print(f"kill rate: {killed}/{len(chosen)} = {100.0 * killed / len(chosen):.0f} %")
    return 0 if killed == len(chosen) else 1


if __name__ == "__main__":
    sys.exit(main())
