"""The sampled force loop against a compliant surface, linearised: its discrete-time model and its limit.

The derivation is in docs/model.md ("The stability map of the sampled force loop").  In short: eq. 2.5
with the PD of eq. 3.5 and the compliant surface, linearised at a point on the surface at rest, is
x' = A x + B lam_f, lam = C x (:func:`arm_contact_model`); the controller holds u over its period
T = controller_dt (zero-order hold) and applies it at once (delay 0) or one period later (delay 1),
and its force law lam_f = lam_d + K_F (lam_d - lam_meas) feeds back -K_F lam_meas.  The exact
discretisation over T, x_{k+1} = Phi x_k + Gamma lam_f,k, closed through that feedback, is stable iff
every eigenvalue of the closed-loop matrix (:func:`closed_loop_matrix`) lies inside the unit circle;
:func:`stability_limit` is the smallest K_F at which one reaches it.  The force filter of
``controller.force_filter`` (f_k = beta f_(k-1) + (1 - beta) lam_meas,k, beta = exp(-2 pi f_c T),
read by the law instead of lam_meas) is one more state.

Only numpy and scipy.linalg.expm; nothing here is compiled, nothing in the loops calls it.
"""
from __future__ import annotations

import math

import numpy as np


def normal_mass(a, l1, l2, q1, q2):
    """The arm's effective mass along the surface normal at q, m_n = 1 / (n M^-1 n^T) with
    n = dr/dq = J / (2 r) (eqs. 2.3-2.5).  Returns (m_n, n, M^-1, r)."""
    c21 = math.cos(q2 - q1)
    M = np.array([[a[0], a[1] * c21], [a[1] * c21, a[2]]])
    Mi = np.linalg.inv(M)
    d = q1 - q2
    r = math.sqrt(l1 * l1 + l2 * l2 + 2.0 * l1 * l2 * math.cos(d))
    J = 2.0 * l1 * l2 * math.sin(d) * np.array([-1.0, 1.0])
    n = J / (2.0 * r)
    return 1.0 / float(n @ Mi @ n), n, Mi, r


def arm_contact_model(a, l1, l2, q1, q2, K_D, Lambda, k, c, R):
    """The arm on the compliant surface, linearised at q (on the surface, at rest): A (4 x 4) and B
    (input: the force law's lam_f, N/m) in x = [dq1, dq2, dq1', dq2'], and the row C with
    lam = F_n / (2 R) = (k delta + c delta') / (2 R), delta = -n dq the penetration:

        M dq'' = -(B_f + K_D e1^T) dq' - Lambda K_D e1^T dq - n^T (k n dq + c n dq') - 2 r n^T lam_f

    (eq. 2.5 with the PD of eq. 3.5, K_D L s with s = e' + Lambda e, e = theta_d - q1; the joints'
    viscous friction B_f = diag(a4, a5); the surface's force F_n n^T along n = dr/dq; the force law's
    -J^T lam_f = -2 r n^T lam_f).  Gravity's and the compensator's gradients are left out (a few
    N m/rad against k |n|^2, 85 N m/rad at k = 1e3 N/m here).  Returns (A, B, C, m_n)."""
    m_n, n, Mi, r = normal_mass(a, l1, l2, q1, q2)
    KD = np.asarray(K_D, dtype=float)
    e1 = np.array([1.0, 0.0])
    Kq = k * np.outer(n, n) + Lambda * np.outer(KD, e1)
    Dq = c * np.outer(n, n) + np.outer(KD, e1) + np.diag([a[3], a[4]])
    A = np.zeros((4, 4))
    A[:2, 2:] = np.eye(2)
    A[2:, :2] = -Mi @ Kq
    A[2:, 2:] = -Mi @ Dq
    B = np.zeros(4)
    B[2:] = -2.0 * r * (Mi @ n)
    C = np.zeros(4)
    C[:2] = -k * n / (2.0 * R)
    C[2:] = -c * n / (2.0 * R)
    return A, B, C, m_n


def _discretise(A, B, T):
    """Phi = exp(A T), Gamma = int_0^T exp(A s) ds B, by the augmented-matrix exponential."""
    from scipy.linalg import expm
    n = A.shape[0]
    E = np.zeros((n + 1, n + 1))
    E[:n, :n] = A
    E[:n, n] = B
    F = expm(E * T)
    return F[:n, :n], F[:n, n]


def closed_loop_matrix(K_F, **kw):
    """The closed loop's transition matrix X0 - K_F G (:func:`loop_parts`, same keywords)."""
    X0, G = loop_parts(**kw)
    return X0 - K_F * G


def loop_parts(*, A, B, C, T, delay=0, sensor_bandwidth=0.0, force_filter=0.0):
    """The closed force loop's transition matrix over one period T for x' = A x + B lam_f, lam = C x.

    The law reads lam_meas,k at tick k (before its update; through the sensor's first-order low-pass
    y' = 2 pi f_b (lam - y) when sensor_bandwidth = f_b > 0), and, with force_filter = f_c > 0, uses
    f_k = beta f_(k-1) + (1 - beta) lam_meas,k (beta = exp(-2 pi f_c T)) in its place; its feedback
    -K_F (that) is held over [t_k, t_k+1) (delay 0) or [t_k+1, t_k+2) (delay 1).
    State: [x, (y), (f_(k-1)), (the law's input one tick ago)].  Returns (X0, G): the loop's matrix
    is X0 - K_F G."""
    n0 = A.shape[0]
    sensor = sensor_bandwidth > 0.0
    n = n0 + (1 if sensor else 0)
    Ac = np.zeros((n, n))
    Ac[:n0, :n0] = A
    Bc = np.zeros(n)
    Bc[:n0] = B
    Cm = np.zeros(n)
    Cm[:n0] = C
    if sensor:
        wb = 2.0 * math.pi * sensor_bandwidth
        Ac[n0] = wb * Cm
        Ac[n0, n0] = -wb
        Cm = np.zeros(n)
        Cm[n0] = 1.0
    Phi, Gam = _discretise(Ac, Bc, T)
    i_f = n if force_filter > 0.0 else None
    i_d = (n + (1 if i_f is not None else 0)) if delay else None
    N = n + (i_f is not None) + (i_d is not None)
    e = np.eye(N)
    used = np.zeros(N)
    used[:n] = Cm                          # lam_meas,k
    if i_f is not None:                    # f_k: what the law reads
        beta = math.exp(-2.0 * math.pi * force_filter * T)
        used = beta * e[i_f] + (1.0 - beta) * used
    X = np.zeros((N, N))
    X[:n, :n] = Phi
    G = np.zeros((N, N))
    G[:n] = np.outer(Gam, e[i_d] if i_d is not None else used)
    if i_f is not None:
        X[i_f] = used                      # f_k is next tick's f_(k-1)
    if i_d is not None:
        X[i_d] = used                      # and the law's input now, next tick's delayed one
    return X, G


def spectral_radius(K_F, parts=None, **kw) -> float:
    """max |eig| of :func:`closed_loop_matrix` (below 1: the linearised loop is stable); ``parts``:
    :func:`loop_parts`' answer, if already computed."""
    X0, G = parts if parts is not None else loop_parts(**kw)
    return float(np.max(np.abs(np.linalg.eigvals(X0 - K_F * G))))


def stability_limit(K_max=10.0, n_grid=200, **kw) -> float:
    """The smallest K_F > 0 at which the spectral radius reaches 1 (0 if the loop is unstable already
    as K_F -> 0, inf if it stays stable up to K_max): a grid, then bisection to 1e-6 relative."""
    P = loop_parts(**kw)

    def rho(kf):
        return spectral_radius(kf, P)

    if rho(0.0) >= 1.0:
        return 0.0
    prev = 0.0
    for kf in np.linspace(0.0, K_max, n_grid + 1)[1:]:
        if rho(kf) >= 1.0:
            lo, hi = prev, float(kf)
            while hi - lo > 1e-6 * hi:
                mid = 0.5 * (lo + hi)
                if rho(mid) >= 1.0:
                    hi = mid
                else:
                    lo = mid
            return 0.5 * (lo + hi)
        prev = float(kf)
    return math.inf
