"""Departures from the printed paper: the printed version fails a check that ours passes.

Each test names the point of ``docs/paper.md`` it demonstrates.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from smcsim import scenarios as sc
from smcsim.control.controllers import ControlOutput
from smcsim.plants.cartpole import CartPoleNominal
from smcsim.plants.mjcf import build_model
from smcsim.sim.engine import simulate


class Rewritten:
    """A library law whose command is rewritten as the paper prints it: ``rewrite`` maps
    our :class:`ControlOutput` to the printed law's."""

    mode_names = ("control",)
    needs_plant_state = False

    def __init__(self, inner, rewrite) -> None:
        self.inner, self.rewrite = inner, rewrite
        self.control_period = inner.control_period
        self.boundary_layer = inner.boundary_layer

    def init(self, n):
        return self.inner.init(n)

    def step(self, state, t, y, y_dot, ref):
        out, new = self.inner.step(state, t, y, y_dot, ref)
        return self.rewrite(out), new


def printed_sign(inner) -> Rewritten:
    """The leading minus sign the paper prints (eqs. 20, 29)."""
    return Rewritten(inner, lambda out: ControlOutput(-out.u, -out.u_eq, -out.u_sw, out.s))


def _sliding(name, controller, overrides, printed):
    setup = sc.build(sc.load(name, overrides), controller)
    ctrl = printed_sign(setup.controller) if printed else setup.controller
    result = simulate(setup.spec, ctrl)
    return result.time, result.sliding[0]


@pytest.mark.parametrize("printed", [False, True])
def test_point1_equivalent_control_sign_eq20(printed):
    """pid-smc-eq (eq. 20 + constant switching) should give s' = -ksc sign(s): |s| falls
    at rate ksc to the surface. The printed sign drives s away."""
    ksc = 2.0
    t, s = _sliding(
        "vdp-track",
        "pid-smc-eq",
        {"dist": "none", "duration": 0.5, "ksc": ksc, "control_period": 1e-3},
        printed,
    )
    expected = np.maximum(np.abs(s[0]) - ksc * t, 0.0)
    dev = np.nanmax(np.abs(np.abs(s) - expected))
    if printed:
        assert dev > 10 * abs(s[0]) or np.isnan(s).any()
    else:
        assert dev < 0.01 * abs(s[0]) + 2 * ksc * 1e-3


class TankLaw:
    """The tank's law as the paper prints it, in its own error ``eps = h - h_d`` and
    surface ``s = Kp eps + Ki int eps``:

    - eq. 60: ``u = -(Kp g)^-1 (Ki eps + Kp f + k s + ksc |s|^a sat(s/phi))``;
    - eq. 59: ``u = -(Kp g)^-1 (Ki eps + Kp f - ksc sgn(s))``.
    """

    mode_names = ("control",)
    needs_plant_state = False

    def __init__(self, spec, values, equation: int) -> None:
        self.model, self.v, self.equation = spec.nominal, values, equation
        self.control_period = spec.control_period
        self.boundary_layer = values["phi"]

    def init(self, n):
        return np.zeros(n)

    def step(self, z, t, y, y_dot, ref):
        v = self.v
        eps = y - ref[0]
        s = v["kp"] * eps + v["ki"] * z
        f, g = self.model.affine(t, y, y_dot)
        if self.equation == 60:
            reach = v["k"] * s + v["ksc"] * np.abs(s) ** v["alpha"] * np.clip(s / v["phi"], -1, 1)
        else:
            reach = -v["ksc"] * np.sign(s)
        u = -(v["ki"] * eps + v["kp"] * f + reach) / (v["kp"] * g)
        # our s is on e = h_d - h: the same surface with the opposite sign
        return ControlOutput(u, u, np.zeros_like(u), -s), z + eps * self.control_period


TANK_STEPS = {
    "anti_windup": "off",
    "duration": 60.0,
    "ref_levels": "20,30",
    "ref_times": "0,30",
    "leak_time": 45.0,
}


def test_point1_eq60_as_printed_is_our_tank_law():
    """Eq. 60 read in its own error h - h_d is our law: the same levels, to rounding, over a
    set-point step with the pump saturated half the time and a leak."""
    config = sc.load("tank-leak", TANK_STEPS)
    setup = sc.build(config, "pid-smc")
    ours = simulate(setup.spec, setup.controller)
    printed = simulate(setup.spec, TankLaw(setup.spec, config.values, 60))
    assert np.mean(ours.applied[0] >= 400.0 - 1e-9) > 0.3  # the pump saturates
    np.testing.assert_allclose(printed.output, ours.output, rtol=0, atol=1e-9)
    np.testing.assert_allclose(printed.sliding, ours.sliding, rtol=1e-9, atol=1e-9)


def test_eq59_switching_sign_drives_s_away_where_eq60_holds_it():
    """Eq. 59 (the constant-rate law) flips eq. 60's switching sign: s' = +ksc sgn(s)."""
    overrides = {
        **TANK_STEPS,
        "level0": 29.0,
        "ref_levels": "30",
        "ref_times": "0",
        "duration": 20.0,
        "ksc": 20.0,
        "k": 0.0,
        "alpha": 0.0,
    }
    config = sc.load("tank-leak", overrides)
    setup = sc.build(config, "pid-smc")
    s59 = simulate(setup.spec, TankLaw(setup.spec, config.values, 59)).sliding[0]
    s60 = simulate(setup.spec, TankLaw(setup.spec, config.values, 60)).sliding[0]
    assert abs(s60[-1]) < 0.05 * abs(s60[0])  # held at the surface
    assert abs(s59[-1]) > abs(s59[0])  # driven away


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
    config = sc.load(
        "cartpole-impulse",
        {
            "dist": dist,
            "dist_amp": 100.0,
            "dist_time": 0.1,
            "dist_width": width,
            "duration": 0.1 + width + 0.001,
            "pid_kp": 0.0,
            "pid_ki": 0.0,
            "pid_kd": 0.0,
            "control_period": 1e-4,
            "physics_step": 1e-4,
        },
    )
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


def eq24(inner, kd: float) -> Rewritten:
    """Eq. 24 as printed, sign corrected: ``u_sw = ksc sgn(s) / g`` (no ``Kd``), so that
    ``s' = -Kd (ksc sgn s + d)``. Ours puts ``ksc`` inside ``(Kd g)^-1`` as eq. 29 does
    (``u_sw = ksc sgn(s) / (Kd g)``): eq. 24's ``u_sw`` is ours times ``Kd``."""

    def rewrite(out: ControlOutput) -> ControlOutput:
        return ControlOutput(out.u_eq + kd * out.u_sw, out.u_eq, kd * out.u_sw, out.s)

    return Rewritten(inner, rewrite)


def _sliding_late(kd, ksc, law="eq25", d=5.0, **overrides):
    """|s| over the last 2 s of Van der Pol under a step d, started on the surface."""
    config = sc.load(
        "vdp-track",
        {
            "dist": "step",
            "dist_amp": d,
            "dist_time": 0.0,
            "duration": 4.0,
            "kd": kd,
            "ksc": ksc,
            "control_period": 1e-3,
            "x10": 0.0,
            "x20": 0.1,
            **overrides,
        },
    )
    setup = sc.build(config, "pid-smc" if law == "eq29" else "pid-smc-eq")
    ctrl = eq24(setup.controller, kd) if law == "eq24" else setup.controller
    result = simulate(setup.spec, ctrl)
    return np.abs(result.sliding[0][result.time > 2.0])


def test_point5_each_scaling_of_ksc_has_its_own_disturbance_bound():
    """Kd = 2, d = 5. Eq. 24 (s' = -Kd (ksc sgn s + d)): ksc > d_max = 5, eq. 35's bound.
    Ours, eq. 25 with the Kd of the switching term (s' = -ksc sgn s - Kd d): ksc > Kd d_max
    = 10. Each is shown on both sides of its own bound."""
    assert _sliding_late(2.0, 4.0, "eq24").max() > 2.0  # below 5: s runs away
    assert _sliding_late(2.0, 6.0, "eq24").max() < 0.05  # above 5: held
    assert _sliding_late(2.0, 7.0).max() > 2.0  # above eq. 35's 5, below 10: runs away
    assert _sliding_late(2.0, 12.0).max() < 0.05  # above 10: held
    # the two are one law: eq. 24 with ksc is ours with Kd ksc
    np.testing.assert_allclose(
        _sliding_late(2.0, 6.0, "eq24"), _sliding_late(2.0, 12.0), rtol=1e-9, atol=1e-12
    )


def test_point5_the_proposed_law_holds_s_where_ksc_s_to_the_alpha_meets_kd_dmax():
    """Eq. 29 (k = 0, a boundary layer thinner than the band): s' = -ksc |s|^a - Kd d
    comes to rest where ksc |s|^a = Kd d_max, |s| = (Kd d / ksc)^(1/a)."""
    for ksc in (20.0, 40.0):
        late = _sliding_late(2.0, ksc, "eq29", k=0.0, phi=0.01, alpha=0.5)
        np.testing.assert_allclose(late[-1], (2.0 * 5.0 / ksc) ** 2, rtol=1e-3)
        assert late.max() == pytest.approx(late[-1], rel=1e-3)  # at rest there


def test_point7_the_papers_law_balances_from_hanging_only_without_limits():
    """With no force or track limit pid-smc settles from theta = pi in 0.14 s, at up to
    4e4 N and with the cart travelling about 1.9 km; under the swing-up's 10 N and
    +-1.5 m it leaves the track, and under 10 N alone it never settles."""
    free = sc.load("cartpole-balance", {"theta0": 3.14159})
    result = sc.run(free, "pid-smc")
    m = sc.scenario_metrics(free, result)
    assert m["success"] and m["settling_time_s"] < 0.2
    assert m["max_abs_u"] > 3e4 and m["max_abs_cart_position_m"] > 1000.0
    limited = sc.load(
        "cartpole-balance", {"theta0": 3.14159, "force_limit": 10.0, "track_limit": 1.5}
    )
    assert sc.run(limited, "pid-smc").status[0].value == "left_track"
    untracked = sc.load("cartpole-balance", {"theta0": 3.14159, "force_limit": 10.0})
    assert not sc.scenario_metrics(untracked, sc.run(untracked, "pid-smc"))["success"]


@pytest.mark.parametrize("theta0", [0.0, 0.2])
def test_point7_k_35_balances_under_10_newtons_on_a_free_track(theta0):
    """k = 35 fails inside the swing-up (tests/scenarios/test_swingup.py), not under the 10 N limit
    as such: from 0 and 0.2 rad on a free track it balances."""
    config = sc.load("cartpole-balance", {"theta0": theta0, "force_limit": 10.0})
    assert config["k"] == 35.0
    assert sc.scenario_metrics(config, sc.run(config, "pid-smc"))["success"]


def _reaching_times(alpha, epsilons, ksc=10.0, dt=1e-5, duration=1.0):
    config = sc.load(
        "vdp-track",
        {
            "dist": "none",
            "duration": duration,
            "control_period": dt,
            "physics_step": dt,
            "reaching_law": "power",
            "switching": "sign",
            "ksc": ksc,
            "alpha": alpha,
        },
    )
    result = sc.run(config, "pid-smc")
    s = result.sliding[0]
    times = [
        result.time[np.argmax(np.abs(s) <= eps)] if np.any(np.abs(s) <= eps) else np.inf
        for eps in epsilons
    ]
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


@pytest.mark.parametrize(
    ("name", "metric", "rel"),
    [("cartpole-balance", "ise", 0.01), ("vdp-track", "rmse", 0.15), ("tank-leak", "ise", 0.001)],
)
def test_phi_is_ours_and_barely_matters_with_the_papers_gains(name, metric, rel):
    """phi = 0.5 on every plant, although s starts near 21 (cart-pole), 5 (Van der Pol) and
    1000 (a tank step): near the surface k s (k = 35) outweighs ksc = 1.5, so a boundary
    layer 10x thinner or 20x wider moves the scenario's figure by at most ``rel``."""
    figures = {}
    for phi in (0.05, 0.5, 10.0):
        config = sc.load(name, {"phi": phi})
        metrics = sc.scenario_metrics(config, sc.run(config, "pid-smc"))
        assert metrics["success"], (name, phi)
        figures[phi] = metrics[metric]
    for phi in (0.05, 10.0):
        assert figures[phi] == pytest.approx(figures[0.5], rel=rel), figures


def test_the_papers_gains_are_kept_apart_from_ours():
    """PAPER_GAINS holds only the gains the paper prints; the values it does
    not give are ours, and a scenario's defaults are the two together."""
    from smcsim.control.controllers import DEFAULT_GAINS, OUR_GAINS, PAPER_GAINS

    assert PAPER_GAINS == {"kp": 105.0, "ki": 4.0, "kd": 0.8, "k": 35.0, "ksc": 1.5}
    assert not set(PAPER_GAINS) & set(OUR_GAINS)
    config = sc.load("cartpole-balance")
    for key, value in DEFAULT_GAINS.items():
        assert config[key] == value, key
