"""Our reaching laws against their closed forms: the super-twisting law's finite-time
convergence (a Lyapunov bound, and the homogeneity that makes it finite-time), and Gao's
discrete-time law's quasi-sliding band on the nominal plant."""

import numpy as np
import pytest
import scipy.linalg

from smcsim import scenarios as sc

KD = 0.8  # the paper's Kd, vdp-track's default
FINE = {"control_period": 1e-4, "physics_step": 1e-4}  # near continuous time


def sliding(overrides, controller="pid-smc"):
    config = sc.load("vdp-track", overrides)
    result = sc.run(config, controller)
    return result.time, result.sliding[0]


def start(e0, e_dot0):
    """vdp-track's initial state for the error (e, e') at t = 0 (y_r = 0.1 sin t)."""
    return {"x10": -e0, "x20": 0.1 - e_dot0}


def reach_time(t, s, tol):
    """The last time |s| exceeds ``tol`` (0 if it never does)."""
    out = np.flatnonzero(np.abs(s) > tol)
    return 0.0 if out.size == 0 else float(t[out[-1]])


def lyapunov_bound(k1, k2, lipschitz, s0):
    """Moreno & Osorio's reaching-time bound of s' = -k1 |s|^(1/2) sgn s + x2,
    x2' = -k2 sgn s + rho, |rho| <= L, from (s0, x2 = 0).

    With zeta = (|s|^(1/2) sgn s, x2): zeta' = |zeta_1|^-1 (A + delta B C) zeta, |delta| <= L.
    A P with (A + delta B C)^T P + P (A + delta B C) <= -Q_L at delta = +-L (so on all of
    [-L, L]) gives V' <= -lambda_min(Q_L) V^(1/2) / lambda_max(P)^(1/2) for V = zeta^T P zeta,
    so T <= 2 lambda_max(P)^(1/2) V0^(1/2) / lambda_min(Q_L). P is searched over solutions
    of the nominal Lyapunov equation; the smallest bound is returned (inf if none holds).
    """
    a = np.array([[-k1 / 2, 0.5], [-k2, 0.0]])
    zeta0 = np.array([np.sqrt(abs(s0)) * np.sign(s0), 0.0])
    best = np.inf
    for q22 in np.logspace(-4, 2, 61):
        for rho in np.linspace(-0.9, 0.9, 19):
            off = rho * np.sqrt(q22)
            p = scipy.linalg.solve_continuous_lyapunov(a.T, -np.array([[1.0, off], [off, q22]]))
            eig_p = np.linalg.eigvalsh(p)
            if eig_p[0] <= 0:
                continue
            q_l = min(
                np.linalg.eigvalsh(-(m.T @ p + p @ m)).min()
                for m in (a + np.array([[0.0, 0.0], [d, 0.0]]) for d in (-lipschitz, lipschitz))
            )
            if q_l > 0:
                v0 = zeta0 @ p @ zeta0
                best = min(best, 2 * np.sqrt(eig_p[-1]) * np.sqrt(v0) / q_l)
    return best


def test_super_twisting_reaches_within_the_lyapunov_bound_under_a_lipschitz_disturbance():
    """d = 10 sin t enters s' as -Kd d, whose rate is bounded by L = 8: with k1 = 3 L^(1/2),
    k2 = 2 L the sliding variable reaches 0 (to 1e-5 of its start) and stays, before the
    closed-form bound; with k2 below L it never does."""
    amp = 10.0
    lipschitz = KD * amp * 1.0
    k1, k2 = 3 * np.sqrt(lipschitz), 2 * lipschitz
    base = {**FINE, **start(5e-4, 0.0), "dist": "sine", "dist_amp": amp, "dist_omega": 1.0}
    base["reaching_law"] = "super-twisting"
    t, s = sliding({**base, "duration": 8.0, "st_k1": k1, "st_k2": k2})
    bound = lyapunov_bound(k1, k2, lipschitz, s[0])
    assert np.isfinite(bound) and bound < 7.0  # the run is long enough to test it
    reached = reach_time(t, s, 1e-5 * abs(s[0]))
    assert reached <= bound
    # the same disturbance against too small a k2: s is never held at 0
    _, weak = sliding({**base, "duration": 8.0, "st_k1": k1, "st_k2": 0.5 * lipschitz})
    assert np.abs(weak[t > 4.0]).max() > 100 * 1e-5 * abs(s[0])


@pytest.mark.parametrize(("law", "ratio"), [("super-twisting", 2.0), ("exponential", 1.0)])
def test_reaching_time_scales_with_the_square_root_of_the_start(law, ratio):
    """Without disturbance the super-twisting loop is homogeneous: s0 four times larger
    reaches the threshold four times larger in exactly twice the time, a finite time that
    grows as |s0|^(1/2). The exponential law's time to a fixed fraction of s0 does not
    grow at all (asymptotic reaching)."""
    gains = {"st_k1": 4.0, "st_k2": 8.0, "k": 5.0, "ksc": 0.0, "switching": "sign"}
    base = {**FINE, "dist": "none", "dist_amp": 0.0, "duration": 6.0, "reaching_law": law}
    times = []
    for scale in (1.0, 4.0):
        t, s = sliding({**base, **gains, **start(0.005 * scale, 0.0)})
        times.append(reach_time(t, s, 1e-4 * abs(s[0])))
    assert times[0] > 0.05
    assert times[1] / times[0] == pytest.approx(ratio, rel=0.03)


def test_discrete_law_holds_gaos_band_on_the_nominal_plant():
    """On the nominal Van der Pol without disturbance (model = plant), Gao's law enters
    the quasi-sliding band |s| <= eps T / (1 - q T) and stays in it, settling on the
    2-cycle s = +-eps T / (2 - q T); the continuous exponential law with the same q and
    eps (k = q, ksc = eps, sign) leaves that band."""
    qt, eps, period = 0.3, 5.0, 0.01
    band, cycle = eps * period / (1 - qt), eps * period / (2 - qt)
    base = {"duration": 10.0, "dist": "none", "dist_amp": 0.0, "switching": "sign"}
    t, s = sliding({**base, "reaching_law": "discrete", "gao_qt": qt, "gao_eps": eps})
    inside = np.flatnonzero(np.abs(s) <= band)
    assert inside.size and t[inside[0]] < 0.5
    assert np.abs(s[inside[0] :]).max() <= band
    steady = np.abs(s[t > 5.0])
    np.testing.assert_allclose(steady, cycle, rtol=0.05)
    t, s = sliding({**base, "reaching_law": "exponential", "k": qt / period, "ksc": eps})
    assert np.abs(s[t > 5.0]).max() > 2 * cycle
    assert np.abs(s[t > 1.0]).max() > band


def test_discrete_laws_default_eps_exceeds_what_the_disturbance_adds_per_period():
    """A disturbance d adds up to (Kd + Kp T/2) d_max T to s over a period (the rate split
    holds Kp T/2 of it); the default eps T exceeds that, and then on vdp-track (d = 10 sin
    t) s stays in the band (eps T + Delta) / (1 - q T) that the disturbance widens
    Gao's eps T / (1 - q T) to."""
    config = sc.load("vdp-track", {"reaching_law": "discrete"})
    period, d_max = config["control_period"], config["dist_amp"]
    delta = (config["kd"] + config["kp"] * period / 2) * d_max * period
    assert config["gao_eps"] * period > delta
    result = sc.run(config, "pid-smc")
    s = result.sliding[0][result.time >= config["transient"]]
    qt = config["gao_qt"]
    assert np.abs(s).max() <= (config["gao_eps"] * period + delta) / (1 - qt)
    assert np.abs(s).max() > config["gao_eps"] * period / (1 - qt)  # d widens the band


def test_discrete_law_refuses_a_decay_outside_0_1():
    with pytest.raises(ValueError, match=r"gao_qt .*\[0, 1\)"):
        sc.load("vdp-track", {"reaching_law": "discrete", "gao_qt": 1.0})


def test_laws_that_switch_with_sign_refuse_a_boundary_layer():
    config = sc.load("vdp-track", {"reaching_law": "super-twisting", "switching": "sat"})
    with pytest.raises(ValueError, match="switches with sign by definition"):
        sc.build(config, "pid-smc")


@pytest.mark.parametrize("controller", ["pid", "lqr"])
def test_a_reaching_law_on_a_law_without_one_is_refused(controller):
    config = sc.load("vdp-track", {"reaching_law": "super-twisting"})
    with pytest.raises(ValueError, match="reaching_law and switching apply to"):
        sc.build(config, controller)
