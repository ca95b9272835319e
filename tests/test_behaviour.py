"""Behaviours checked against their definitions: disturbances, the multi-rate zero-order hold, the
constraint's stabilisation off the constraint, seeds and noise identity, what the rule-base table holds."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import welch

import _arm
from conftest import experiment, run

DT = 1e-3


# ----------------------------------------------------------------------------- torque disturbances


def test_torque_step_and_sine_are_their_definitions():
    """tau_d = A on [t_start, t_end) on its joint; A sin(2 pi f (t - t_start) + phase) on the other."""
    sets = ["simulation.t_end=1.0",
            "disturbances=[{type: torque_step, joint: 1, t_start: 0.2, t_end: 0.6, amplitude: 0.7},"
            " {type: torque_sine, joint: 2, t_start: 0.3, t_end: 0.9, amplitude: 0.4, frequency: 3.0, phase: 0.8}]"]
    df = run("headline", sets).signals
    t = df["t"].to_numpy()
    step = np.where((t >= 0.2) & (t < 0.6), 0.7, 0.0)
    on = (t >= 0.3) & (t < 0.9)
    sine = np.where(on, 0.4 * np.sin(2 * np.pi * 3.0 * (t - 0.3) + 0.8), 0.0)
    np.testing.assert_allclose(df["tau_d1"], step, rtol=0, atol=1e-15)
    np.testing.assert_allclose(df["tau_d2"], sine, rtol=0, atol=1e-12)
    assert abs(df["tau_d2"][np.argmin(np.abs(t - 0.3))] - 0.4 * math.sin(0.8)) < 1e-12   # the phase at t_start


def _noise_run(sets, t_end=4.0):
    return run("headline", [f"simulation.t_end={t_end}", "controller.compensator.type=none",
                            "controller.robust.K_z=0", *sets]).signals


def test_torque_noise_rms_band_and_joint():
    """Band-limited noise: the requested RMS (statistically), power below the cut-off, on its joint only."""
    rms, bw = 0.3, 20.0
    df = _noise_run([f"disturbances=[{{type: torque_noise, joint: 2, rms: {rms}, bandwidth: {bw}, t_start: 0.5}}]"])
    t, x = df["t"].to_numpy(), df["tau_d2"].to_numpy()
    assert np.all(df["tau_d1"] == 0.0)
    assert np.all(x[t < 0.5] == 0.0) and np.all(x[t >= 0.5] != 0.0)
    on = x[t >= 0.5]
    # 3.5 s of noise of bandwidth 20 Hz hold about 2 B T = 140 independent samples: the sample RMS
    # is within 3 / sqrt(2 * 140) = 18 % of the true one with probability 99.7 %
    assert np.sqrt(np.mean(on ** 2)) == pytest.approx(rms, rel=0.18)
    f, pxx = welch(on, fs=1 / DT, nperseg=1024)
    below, above = pxx[f < bw].mean(), pxx[f > 4 * bw].mean()
    assert above < 1e-3 * below            # 4th order: -48 dB two octaves above the cut-off


def test_noise_rms_is_exact_in_expectation():
    """Over many independent streams the mean square is 1 (the filter's noise gain divides it out)."""
    from nfexp.models.disturbances import NoiseStream

    ms = [np.mean(NoiseStream([7, k], 25.0, 5e-4).take(20000) ** 2) for k in range(40)]
    # each 10 s stream has ~500 independent samples: mean square 1 +- 0.063; the mean of 40: +- 0.01
    assert np.mean(ms) == pytest.approx(1.0, abs=0.035)
    white = NoiseStream([7, 0], 5000.0, 5e-4).take(40000)     # above Nyquist: white, unit variance
    assert np.var(white) == pytest.approx(1.0, abs=0.03)


@pytest.mark.parametrize("mode", ["continuous", "sampled"])
def test_force_noise_enters_the_sensor_not_the_plant(mode):
    """lam_meas = lam + noise with the requested RMS (N units: rms / 2R); the controller's force law
    uses lam_meas; tau_d stays zero.

    Sampled, lam_meas is the force just before the tick's new u, which differs from the logged lam
    by a jump; K_F = 0.5 keeps that small (the force loop's pole at z = -K_F), and the same run
    without noise measures it.
    """
    from conftest import experiment as exp_of

    sets = ["constraint.radius=0.55", f"simulation.controller={mode}", "controller.gains.K_F=0.5"]
    noisy = sets + ["disturbances=[{type: force_noise, rms: 1.1, unit: N, bandwidth: 50.0, t_start: 0.2}]"]
    df = _noise_run(noisy)
    quiet = _noise_run(sets)
    exp = exp_of("headline", noisy)
    t = df["t"].to_numpy()
    noise = (df["lam_meas"] - df["lam"]).to_numpy()
    jump = (quiet["lam_meas"] - quiet["lam"]).to_numpy()
    late = t >= 0.5
    rms = 1.1 / (2 * 0.55)
    assert np.sqrt(np.mean(jump[late] ** 2)) < 0.05 * rms
    if mode == "continuous":
        assert np.all(noise[t < 0.2] == 0.0)
    assert np.sqrt(np.mean(noise[late] ** 2)) == pytest.approx(rms, rel=0.12)
    assert np.all(df[["tau_d1", "tau_d2"]].to_numpy() == 0.0)
    p = _arm.phys_of(exp)
    _, J = _arm.constraint(p, df["q1"].to_numpy(), df["q2"].to_numpy())
    KF = exp.controller.gains.K_F
    lam_d, lam_meas = df["lam_d"].to_numpy(), df["lam_meas"].to_numpy()
    if mode == "continuous":     # (sampled: uf is held from the tick, q moves on)
        np.testing.assert_allclose(df["uf1"], J[:, 0] * (lam_d + KF * (lam_d - lam_meas)), atol=1e-10)
    assert np.abs(J[:, 0] * KF * noise).max() > 0.05          # the noise is large enough to be seen in uf


def test_parameter_change_acts_on_the_plant():
    """After t the rows satisfy the equations of motion with the scaled a_i, and not with the old ones."""
    sets = ["simulation.t_end=1.0", "constraint.radius=0.58",
            "disturbances=[{type: parameter_change, t: 0.4, scale: {a1: 1.5, a6: 0.8, a4: 3.0}}]"]
    exp = experiment("headline", sets)
    df = run("headline", sets).signals
    t = df["t"].to_numpy()
    a = np.array(exp.plant.lumped())
    a_new = a * [1.5, 1, 1, 3.0, 1, 0.8, 1]
    q1, q2, dq1, dq2 = (df[c].to_numpy() for c in ("q1", "q2", "dq1", "dq2"))
    ddq = df[["ddq1", "ddq2"]].to_numpy()
    u, lam = df[["u1", "u2"]].to_numpy(), df["lam"].to_numpy()
    _, J = _arm.constraint(_arm.phys_of(exp), q1, q2)

    def residual(a):
        # eq. 2.5 in the lumped parameters, written out here
        c21, s21 = np.cos(q2 - q1), np.sin(q2 - q1)
        r1 = a[0] * ddq[:, 0] + a[1] * c21 * ddq[:, 1] - a[1] * s21 * dq2 ** 2 + a[3] * dq1 + a[5] * np.cos(q1)
        r2 = a[1] * c21 * ddq[:, 0] + a[2] * ddq[:, 1] + a[1] * s21 * dq1 ** 2 + a[4] * dq2 + a[6] * np.cos(q2)
        return np.stack([r1, r2], 1) - u - J * lam[:, None]

    before, after = t < 0.4, t >= 0.4
    assert np.abs(residual(a)[before]).max() < 1e-9
    assert np.abs(residual(a_new)[after]).max() < 1e-9
    assert np.abs(residual(a)[after]).max() > 0.1


# ----------------------------------------------------------------------------- seeds and noise identity

NOISES = ("{type: torque_noise, joint: 1, rms: 0.2, bandwidth: 15.0}",
          "{type: force_noise, rms: 0.4, bandwidth: 60.0}")


def _noise_of(disturbances, seed=0):
    df = run("headline", ["simulation.t_end=0.5", f"seed={seed}",
                          "disturbances=[" + ", ".join(disturbances) + "]"]).signals
    return df["tau_d1"].to_numpy(), (df["lam_meas"] - df["lam"]).to_numpy()


def test_same_seed_same_bytes(tmp_path):
    from nfexp.config import load_experiment
    from nfexp.runs import run_to_folder

    from conftest import EXPERIMENTS

    sets = ["simulation.t_end=0.3", "seed=11", "disturbances=[" + ", ".join(NOISES) + "]"]
    a, b = (run_to_folder(load_experiment(EXPERIMENTS / "headline.yaml", sets=sets), tmp_path / n) for n in "ab")
    for f in ("timeseries.parquet", "rulebase.parquet", "config.resolved.yaml"):
        assert (a.folder / f).read_bytes() == (b.folder / f).read_bytes(), f


def test_other_seed_other_noise():
    (t0, f0), (t1, f1) = _noise_of(NOISES, seed=0), _noise_of(NOISES, seed=1)
    assert np.abs(t0 - t1).max() > 0.05 and np.abs(f0 - f1).max() > 0.1
    assert abs(np.corrcoef(t0, t1)[0, 1]) < 0.5


def test_noise_does_not_depend_on_the_other_events():
    """Insert a torque step before the noise events, or swap their order: the realisations stay."""
    base_t, base_f = _noise_of(NOISES)
    step = "{type: torque_step, joint: 2, amplitude: 0.1}"
    t2, f2 = _noise_of((step, *NOISES))
    t3, f3 = _noise_of(tuple(reversed(NOISES)))
    np.testing.assert_array_equal(base_t, t2)
    np.testing.assert_array_equal(base_t, t3)
    # the sensor noise is lam_meas - lam, where lam moves with the plant: compare the noise itself
    np.testing.assert_allclose(base_f, f3, rtol=0, atol=1e-12)
    np.testing.assert_allclose(base_f, f2, rtol=0, atol=1e-12)


def test_rms_scales_one_realisation_and_own_seed_changes_it():
    t_a, _ = _noise_of(("{type: torque_noise, joint: 1, rms: 0.2, bandwidth: 15.0}",))
    t_b, _ = _noise_of(("{type: torque_noise, joint: 1, rms: 0.6, bandwidth: 15.0}",))
    t_c, _ = _noise_of(("{type: torque_noise, joint: 1, rms: 0.2, bandwidth: 15.0, seed: 9}",))
    np.testing.assert_allclose(t_b, 3.0 * t_a, rtol=1e-12, atol=1e-15)
    assert abs(np.corrcoef(t_a, t_c)[0, 1]) < 0.5


def test_two_noises_with_one_identity_are_refused():
    from nfexp.config import ConfigError, load_experiment

    with pytest.raises(ConfigError) as ei:
        load_experiment(text="disturbances: [{type: torque_noise, joint: 1, rms: 0.1},"
                             " {type: torque_noise, joint: 1, rms: 0.2}]\n")
    (p,) = ei.value.problems
    assert p.path == "disturbances[1].seed" and "own seed" in p.reason
    load_experiment(text="disturbances: [{type: torque_noise, joint: 1, rms: 0.1},"
                         " {type: torque_noise, joint: 1, rms: 0.2, seed: 1}]\n")


# ----------------------------------------------------------------------------- zero-order hold


@pytest.mark.parametrize("m", [1, 4, 7])
def test_multirate_zero_order_hold(m):
    """controller_dt = m dt: u and its parts are constant between ticks and change at the ticks."""
    df = run("headline", ["simulation.t_end=0.5", "simulation.controller=sampled",
                          f"simulation.controller_dt={m * DT}", "output.rulebase_every=1"]).signals
    n = np.arange(len(df))
    u = df[["u1", "u2", "uc1", "upd1", "uf1", "ur1"]].to_numpy()
    change = np.any(np.diff(u, axis=0) != 0.0, axis=1)          # between row i and row i+1
    at_tick = (n[1:] % m) == 0
    assert not np.any(change[~at_tick]), "u changed between ticks"
    assert np.mean(change[at_tick]) > 0.95, "u did not change at the ticks"
    # the tracking signals are the current ones at every row (the error really made)
    np.testing.assert_allclose(df["e"], df["theta_d"] - df["q1"], atol=1e-15)
    if m > 1:
        assert np.any(np.diff(df["e"].to_numpy())[~at_tick] != 0.0)


def test_sampled_rulebase_rows_are_what_the_controller_used():
    """At every tick the rule-base row and the signal row agree: ||W|| of the row is W_norm."""
    r = run("headline", ["simulation.t_end=0.3", "simulation.controller=sampled", "simulation.controller_dt=0.003",
                         "output.rulebase_every=3"])
    NR = 54
    W = r.rulebase.filter(regex=r"^W_").to_numpy()
    assert W.shape[1] == NR
    wn = r.signals.set_index("t")["W_norm"]
    for t, norm in zip(r.rulebase["t"], np.linalg.norm(W, axis=1)):
        assert wn.loc[t] == pytest.approx(norm, rel=1e-14)
    assert np.ptp(np.linalg.norm(W, axis=1)) > 0.01          # it learnt, so a one-period lag would show


# ----------------------------------------------------------------------------- off the constraint


@pytest.mark.parametrize("alpha,beta", [(20.0, 20.0), (5.0, 30.0), (0.0, 0.0)])
def test_start_off_the_constraint_follows_the_baumgarte_law(alpha, beta):
    """h'' + 2 alpha h' + beta^2 h = 0 with h(0) = h0, h'(0) = J q'(0) = 0 (the arm turns rigidly)."""
    off = 0.05
    sets = ["simulation.t_end=0.6", f"simulation.initial.constraint_offset={off}",
            f"simulation.baumgarte.alpha={alpha}", f"simulation.baumgarte.beta={beta}",
            "simulation.initial.dtheta=0.3", "constraint.radius=0.55"]
    exp = experiment("computed-torque", sets)
    df = run("computed-torque", sets).signals
    l1, l2, R = exp.plant.l1, exp.plant.l2, exp.constraint.radius
    delta = math.acos((R * R - l1 * l1 - l2 * l2) / (2 * l1 * l2))
    h0 = 2 * l1 * l2 * (math.cos(delta + off) - math.cos(delta))
    t = df["t"].to_numpy()
    if alpha == beta:
        h = h0 * (1 + alpha * t) * np.exp(-alpha * t)
    elif beta > alpha:
        w = math.sqrt(beta ** 2 - alpha ** 2)
        h = h0 * np.exp(-alpha * t) * (np.cos(w * t) + alpha / w * np.sin(w * t))
    else:
        h = np.full_like(t, h0)
    assert df["h"].iloc[0] == pytest.approx(h0, rel=1e-12)
    np.testing.assert_allclose(df["h"].to_numpy(), h, rtol=0, atol=1e-6 * abs(h0))
    assert abs(h0) > 1e-3
