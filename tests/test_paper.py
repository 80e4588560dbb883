"""Departures from the printed paper: the printed version fails a check that ours passes.

Each test names the point of ``docs/paper.md`` it demonstrates.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from smcsim import scenarios as sc
from smcsim.controllers import ControlOutput
from smcsim.engine import simulate
from smcsim.plants.cartpole import CartPoleNominal
from smcsim.plants.mjcf import build_model


class PrintedSign:
    """A library law with the leading minus sign the paper prints (eqs. 20, 29, 60)."""

    mode_names = ("control",)
    needs_plant_state = False

    def __init__(self, inner) -> None:
        self.inner = inner
        self.control_period = inner.control_period
        self.boundary_layer = inner.boundary_layer

    def init(self, n):
        return self.inner.init(n)

    def step(self, state, t, y, y_dot, ref):
        out, new = self.inner.step(state, t, y, y_dot, ref)
        return ControlOutput(-out.u, -out.u_eq, -out.u_sw, out.s), new


def _sliding(name, controller, overrides, printed):
    setup = sc.build(sc.load(name, overrides), controller)
    ctrl = PrintedSign(setup.controller) if printed else setup.controller
    result = simulate(setup.spec, ctrl)
    return result.time, result.sliding[0]


@pytest.mark.parametrize("printed", [False, True])
def test_point1_equivalent_control_sign_eq20(printed):
    """pid-smc-eq (eq. 20 + constant switching) should give s' = -ksc sign(s): |s| falls
    at rate ksc to the surface. The printed sign drives s away."""
    ksc = 2.0
    t, s = _sliding("vdp-track", "pid-smc-eq",
                    {"dist": "none", "duration": 0.5, "ksc": ksc, "control_period": 1e-3},
                    printed)  # fmt: skip
    expected = np.maximum(np.abs(s[0]) - ksc * t, 0.0)
    dev = np.nanmax(np.abs(np.abs(s) - expected))
    if printed:
        assert dev > 10 * abs(s[0]) or np.isnan(s).any()
    else:
        assert dev < 0.01 * abs(s[0]) + 2 * ksc * 1e-3


@pytest.mark.parametrize("printed", [False, True])
def test_point1_tank_sign_eq60(printed):
    """The tank's law (relative degree one) should realise s' = -k s - ksc |s|^a sat(s/phi)
    while the pump is not saturated; the printed eq. 60 sign makes |s| grow instead."""
    overrides = {"duration": 5.0, "level0": 29.99, "ref_levels": "30,30", "ref_times": "0,100",
                 "k": 1.0, "ksc": 0.0, "leak_k": 0.0, "control_period": 0.01}  # fmt: skip
    t, s = _sliding("tank-leak", "pid-smc", overrides, printed)
    if printed:
        assert abs(s[-1]) > abs(s[0])  # driven away
    else:
        np.testing.assert_allclose(s, s[0] * np.exp(-t), rtol=0.03, atol=0.01 * abs(s[0]))


def _eq48(theta, w, force, *, restored):
    m, big, inertia, com, g = 0.1, 1.0, 0.006, 0.3, 9.8
    ml = m * com
    total = big + m if restored else 1.0
    num = total * m * g * com * np.sin(theta) - ml**2 * np.cos(theta) * np.sin(theta) * w**2
    num = num + force * ml * np.cos(theta)
    den = ml**2 * np.cos(theta) ** 2 - total * (inertia + m * com**2)
    return num / den


def test_point2_printed_pendulum_equation_disagrees_with_mujoco():
    model = build_model()
    data = mujoco.MjData(model)
    nominal = CartPoleNominal()
    rng = np.random.default_rng(0)
    worst = {"printed": 0.0, "restored": 0.0, "ours": 0.0}
    for _ in range(200):
        theta, w, force = rng.uniform(-1.2, 1.2), rng.uniform(-8, 8), rng.uniform(-20, 20)
        data.qpos[:] = [0.0, theta]
        data.qvel[:] = [0.0, w]
        data.ctrl[:] = force
        mujoco.mj_forward(model, data)
        truth = data.qacc[1]
        _, ours = nominal.accelerations(theta, w, force)
        worst["ours"] = max(worst["ours"], abs(float(ours) - truth))
        for kind in ("printed", "restored"):
            err = abs(_eq48(theta, w, force, restored=kind == "restored") - truth)
            worst[kind] = max(worst[kind], err)
    assert worst["ours"] < 1e-8
    assert worst["printed"] > 10.0 and worst["restored"] > 10.0  # tens of rad/s^2


def test_point3_tank_units():
    """k = 55 read in cm^2.5/s (outflow 55 sqrt(h) cm^3/s = 198 sqrt(h) L/h) tops out near
    4 cm at the full 400 L/h, below every set point; read in (L/h)/sqrt(cm) the set points
    are reached."""
    wrong = 55 * 3.6  # the same k in (L/h)/sqrt(cm)
    for discharge, reaches in ((55.0, True), (wrong, False)):
        config = sc.load(
            "tank-leak",
            {"discharge": discharge, "duration": 600.0, "leak_k": 0.0, "level0": 2.0},
        )
        result = sc.run(config, "pid-smc")
        top = np.nanmax(result.output[0])
        if reaches:
            assert top >= 30.0
        else:
            assert top == pytest.approx((400 / wrong) ** 2, rel=0.02)  # about 4.1 cm
            assert top < 5.0


def _theta_rate_jump(dist, width=1e-4):
    """theta' just after a disturbance of area 100 starting at 0.1 s less theta' before it
    (upright at rest, no control, 0.1 ms physics); ``width`` is the pulse's (s)."""
    config = sc.load("cartpole-impulse", {
        "dist": dist, "dist_amp": 100.0, "dist_time": 0.1, "dist_width": width,
        "duration": 0.1 + width + 0.001, "pid_kp": 0.0, "pid_ki": 0.0, "pid_kd": 0.0,
        "control_period": 1e-4, "physics_step": 1e-4,
    })  # fmt: skip
    result = sc.run(config, "pid")
    rate = result.state_of("theta_dot_radps")[0]
    start = np.searchsorted(result.time, 0.1 - 1e-9)
    end = np.searchsorted(result.time, 0.1 + width - 1e-9)
    return rate[end] - rate[start]


def test_point4_the_impulse_is_a_jump_of_100_rad_per_s():
    """1000 p_w(10 t) with p_w of unit area has area 100: as w -> 0 the theta' jump tends to
    100 rad/s, the jump of the literal impulse (reading it as 1000 delta(t) would give
    1000)."""
    jumps = [_theta_rate_jump("pulse", w) for w in (0.02, 0.005, 0.001)]
    errors = [abs(j - 100.0) for j in jumps]
    assert errors[0] > errors[1] > errors[2] and errors[2] < 1.0
    assert _theta_rate_jump("impulse") == pytest.approx(100.0, abs=1e-6)


def _held(kd, ksc, d=5.0):
    """max |s| over the last 2 s of Van der Pol under a step d with s' = -ksc sign(s) - Kd d."""
    config = sc.load("vdp-track", {
        "dist": "step", "dist_amp": d, "dist_time": 0.0, "duration": 4.0, "kd": kd,
        "ksc": ksc, "control_period": 1e-3, "x10": 0.0, "x20": 0.1,  # on the surface at 0
    })  # fmt: skip
    result = sc.run(config, "pid-smc-eq")
    return np.nanmax(np.abs(result.sliding[0][result.time > 2.0]))


def test_point5_the_disturbance_bound_is_ksc_above_kd_dmax():
    # Kd = 2, d = 5: ksc = 7 meets the paper's ksc > d_max yet cannot hold s near 0
    assert _held(kd=2.0, ksc=7.0) > 2.0
    assert _held(kd=2.0, ksc=12.0) < 0.1  # ksc > Kd d_max = 10 holds it
    # Kd = 0.8: ksc = 4.5 fails the paper's condition (< 5) yet holds s (> Kd d_max = 4)
    assert _held(kd=0.8, ksc=4.5) < 0.1


def _reaching_times(alpha, epsilons, ksc=10.0, dt=1e-5, duration=1.0):
    config = sc.load("vdp-track", {
        "dist": "none", "duration": duration, "control_period": dt, "physics_step": dt,
        "reaching_law": "power", "switching": "sign", "ksc": ksc, "alpha": alpha,
    })  # fmt: skip
    result = sc.run(config, "pid-smc")
    s = result.sliding[0]
    times = [result.time[np.argmax(np.abs(s) <= eps)] if np.any(np.abs(s) <= eps) else np.inf
             for eps in epsilons]  # fmt: skip
    return abs(s[0]), np.array(times)


def test_point6_alpha_below_one_reaches_in_finite_time_above_one_only_asymptotically():
    ksc, eps = 10.0, np.array([1e-1, 1e-2, 1e-3])
    s0, t = _reaching_times(0.5, eps, ksc)
    finite = s0**0.5 / (ksc * 0.5)  # the closed-form reaching time of s' = -ksc |s|^a sign s
    # the time to fall below eps is the finite time less the time from eps to 0
    np.testing.assert_allclose(t + eps**0.5 / (ksc * 0.5), finite, rtol=0.01, atol=2e-4)
    s0, t = _reaching_times(1.0, eps, ksc)
    np.testing.assert_allclose(t, np.log(s0 / eps) / ksc, rtol=0.01)  # grows like ln(1/eps)
    assert np.all(np.diff(t) == pytest.approx(np.log(10) / ksc, rel=0.01))


def test_figures_are_written_as_png(tmp_path, capsys):
    from matplotlib.image import imread

    from smcsim.cli import main

    assert main(["figures", "--out", str(tmp_path), "--only", "4", "9"]) == 0
    for n in (4, 9):
        image = imread(tmp_path / f"fig{n}.png")
        assert image.ndim == 3 and image.shape[0] > 200 and image.shape[1] > 400
    assert not list(tmp_path.glob(".*.tmp"))
    assert main(["figures", "--out", str(tmp_path), "--only", "8"]) == 2
    assert "no figure 8; figures: 3, 4, 5, 6, 7, 9, 10, 11" in capsys.readouterr().err
    (tmp_path / "a-file").write_text("")
    assert main(["figures", "--out", str(tmp_path / "a-file")]) == 2
    assert main(["figures", "--out", str(tmp_path / "new" / "dir"), "--only", "4"]) == 0
    assert (tmp_path / "new" / "dir" / "fig4.png").is_file()
