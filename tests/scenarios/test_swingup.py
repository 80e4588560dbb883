"""Swing-up from hanging on our model and on foreign MuJoCo cart-poles."""

import mujoco
import numpy as np
import pytest

from smcsim import scenarios as sc
from smcsim.adapters.policy import make_policy, run_policy
from smcsim.control.swingup import BALANCE, CAPTURE, SWING, SwingUpGains
from smcsim.models.foreign import (
    NAMES,
    foreign_cartpole,
    foreign_models,
    hanging_state,
    perturbed_hanging,
)
from smcsim.plants.cartpole import wrap_angle
from smcsim.plants.mjcf import build_model, read_cartpole
from smcsim.result import Status
from smcsim.sim.metrics import swingup_metrics

FOREIGN = foreign_models()


def test_scenario_swings_up_from_perturbed_hanging_states():
    config = sc.load("cartpole-swingup")
    n = 5
    batch = perturbed_hanging(n, np.random.default_rng(7))
    batch["theta0"][0], batch["x0"][0], batch["theta_dot0"][0], batch["x_dot0"][0] = np.pi, 0, 0, 0
    result = sc.run(config, n=n, batch=batch)
    for i in range(n):
        m = swingup_metrics(result, i, force_limit=10.0, track_limit=1.5)
        assert m["success"], (i, m)
        assert m["swingup_time_s"] <= 3.0, (i, m)
        assert result.status[i] == Status.OK
        assert np.all(np.abs(result.applied[i]) <= 10.0)
        assert np.all(np.abs(result.state[i, :, 0]) < 1.5 - 1e-3)


def test_mode_trace_goes_swing_capture_balance():
    result = sc.run(sc.load("cartpole-swingup"))
    mode = result.mode[0]
    switches = np.flatnonzero(np.diff(mode)) + 1
    assert mode[0] == SWING and mode[-1] == BALANCE
    sequence = [int(mode[0]), *(int(mode[k]) for k in switches)]
    assert sequence[:3] == [SWING, CAPTURE, BALANCE]
    assert result.mode_names == ("swing-up", "capture", "balance")
    assert 1.0 < result.time[switches[0]] < 3.0


def _criteria(model, out, geometry):
    theta = np.abs(wrap_angle(out["state"][:, 1]))
    x = np.abs(out["state"][:, 0])
    last = out["time"] >= out["time"][-1] - 2.0
    lo, hi = geometry.ctrl_range
    assert np.all(out["ctrl"][:, geometry.actuator] >= lo - 1e-12)
    assert np.all(out["ctrl"][:, geometry.actuator] <= hi + 1e-12)
    assert np.all(np.abs(out["force"]) <= geometry.force_limit + 1e-9)
    assert np.all(x < geometry.track_limit - 1e-3)
    assert theta[last].max() < 0.05 and x[last].max() < 0.1
    above = np.flatnonzero(theta >= 0.1)
    return out["time"][above[-1] + 1]


@pytest.mark.parametrize("name", list(FOREIGN))
@pytest.mark.parametrize("seed", [0, 1])
def test_policy_swings_up_foreign_models(name, seed):
    model = FOREIGN[name]
    geometry = read_cartpole(model, **NAMES)
    policy = make_policy(model, "swingup", control_period=0.01, **NAMES)
    qpos, qvel = hanging_state(model, geometry, np.random.default_rng(seed))
    out = run_policy(model, policy, duration=10.0, qpos0=qpos, qvel0=qvel)
    t_up = _criteria(model, out, geometry)
    assert t_up < 6.0


def test_policy_reads_the_foreign_parameters():
    model = FOREIGN["long-geared-rk4"]
    geo = read_cartpole(model, **NAMES)
    assert geo.params.pole_com == pytest.approx(0.5)
    assert geo.params.pole_mass == pytest.approx(0.1) and geo.params.cart_mass == pytest.approx(1.0)
    assert geo.params.gravity == pytest.approx(9.81)
    assert geo.newton_per_ctrl == pytest.approx(10.0) and geo.force_limit == pytest.approx(10.0)
    assert geo.track_limit == pytest.approx(1.8) and geo.timestep == pytest.approx(0.01)
    # uniform capsule about its centre: m (3 r^2 + L^2) / 12 for the cylinder part, roughly
    assert 0.1 * 1.0**2 / 12 * 0.95 < geo.params.pole_inertia < 0.1 * 1.04**2 / 12 * 1.05
    flipped = read_cartpole(FOREIGN["flipped-hinge"], **NAMES)
    assert flipped.angle_sign == -1.0 and flipped.angle_offset == 0.0
    hanging = read_cartpole(FOREIGN["hanging-at-zero-damped"], **NAMES)
    assert hanging.angle_offset == pytest.approx(np.pi)
    assert hanging.params.hinge_damping == pytest.approx(
        0.002
    ) and hanging.slider_damping == pytest.approx(0.1)
    ours = read_cartpole(build_model())
    assert ours.params.pole_inertia == pytest.approx(
        0.006
    ) and ours.params.pole_com == pytest.approx(0.3)
    assert ours.force_limit is None and ours.track_limit is None


# long tracks: the paper's balance laws do not regulate the cart, which drifts
BALANCE_MODELS = {
    name: model
    for name, model in foreign_models(track=10.0).items()
    if name in ("long-geared-rk4", "flipped-hinge")
}


@pytest.mark.parametrize("controller", ["pid-smc", "pid-smc-eq", "smc", "pid"])
@pytest.mark.parametrize("name", list(BALANCE_MODELS))
def test_balance_policies_work_on_foreign_models(controller, name):
    model = BALANCE_MODELS[name]
    geo = read_cartpole(model, **NAMES)
    policy = make_policy(model, controller, control_period=0.01, **NAMES)
    qpos, qvel = np.zeros(model.nq), np.zeros(model.nv)
    qpos[geo.hinge_qpos] = 0.05 / geo.angle_sign  # theta = 0.05 rad
    out = run_policy(model, policy, duration=3.0, qpos0=qpos, qvel0=qvel)
    theta = np.abs(wrap_angle(out["state"][:, 1]))
    assert theta.max() <= 0.06  # held, never falling
    # pid-smc-eq decays on the surface's slow pole (-0.038 1/s with the paper's gains)
    settled = 0.03 if controller == "pid-smc-eq" else 0.005
    assert theta[out["time"] >= 2.0].max() < settled
    lo, hi = geo.ctrl_range
    assert np.all((out["ctrl"][:, geo.actuator] >= lo) & (out["ctrl"][:, geo.actuator] <= hi))


def test_policy_output_is_the_ctrl_vector_and_holds():
    model = build_model(force_limit=100.0, track_limit=1.5)
    policy = make_policy(model, "pid-smc", control_period=0.01)
    qpos, qvel = np.array([0.0, 0.01]), np.zeros(2)
    first = policy(0.0, qpos, qvel)
    assert first.shape == (model.nu,) and 0 < abs(first[0]) < 100.0
    assert np.array_equal(policy(0.005, qpos, qvel + 1.0), first)  # held until 0.01 s
    assert not np.array_equal(policy(0.01, qpos, qvel + 1.0), first)
    batch = policy.force(0.0, np.tile([0.0, 0.1], (3, 1)), np.zeros((3, 2)))
    assert batch.shape == (3,)


def _model_without_slider():
    spec = mujoco.MjSpec()
    body = spec.worldbody.add_body(name="pole")
    body.add_joint(name="hinge", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 1, 0])
    body.add_geom(
        type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, 0, 0, 0, 0.5], size=[0.02, 0, 0]
    )
    return spec.compile()


def test_nonsensical_models_fail_clearly():
    model = foreign_cartpole()
    zero = foreign_cartpole()
    zero.body_mass[zero.body("stick").id] = 0.0
    with pytest.raises(ValueError, match=r"pole mass must be > 0"):
        make_policy(zero, **NAMES)
    with pytest.raises(ValueError, match=r"slider: no joint named 'slider'.*rail_joint"):
        make_policy(model)
    with pytest.raises(ValueError, match=r"hinge: no joint named 'axle'"):
        make_policy(model, slider="rail_joint", hinge="axle")
    with pytest.raises(ValueError, match=r"slider: no joint named 'slider'"):
        make_policy(_model_without_slider())
    with pytest.raises(ValueError, match=r"slider: joint 'pivot' must be a slide joint"):
        make_policy(model, slider="pivot", hinge="rail_joint")
    vertical = foreign_cartpole(hinge_axis=(0.0, 0.0, 1.0))
    with pytest.raises(ValueError, match="hinge axis must be horizontal"):
        make_policy(vertical, **NAMES)
    with pytest.raises(ValueError, match="no actuator named 'motor'"):
        make_policy(model, actuator="motor", **NAMES)
    with pytest.raises(ValueError, match="integer multiple"):
        make_policy(model, control_period=0.015, **NAMES)
    with pytest.raises(ValueError, match="controller must be one of"):
        make_policy(model, "mpc", **NAMES)
    with pytest.raises(ValueError, match=r"must be a compiled mujoco\.MjModel"):
        make_policy("cartpole.xml")
    with pytest.raises(ValueError, match="release_angle"):
        SwingUpGains(capture_angle=0.5, release_angle=0.4)


def test_swingup_needs_a_force_limit_in_the_scenario():
    with pytest.raises(ValueError, match="force_limit must be finite"):
        sc.run(sc.load("cartpole-swingup", {"force_limit": "inf", "duration": 0.1}))


def test_why_the_swingup_balances_with_k_5_not_the_papers_35():
    """Under the 10 N limit the saturated law with k = 35 loses the pole; k = 5 holds it."""
    outcome = {}
    for k in (35.0, 5.0):
        config = sc.load("cartpole-swingup", {"theta0": 0.0, "x0": 0.5, "duration": 6.0, "k": k})
        result = sc.run(config)
        outcome[k] = swingup_metrics(result, force_limit=10.0, track_limit=1.5)["success"]
    assert outcome == {35.0: False, 5.0: True}


def test_the_swingup_gains_are_described_once():
    """The swing_* scenario parameters are made from swingup.GAIN_RANGES, and
    SwingUpGains refuses what the parameters refuse (accel_fraction from 0.01)."""
    from smcsim.control.swingup import GAIN_RANGES, SwingUpGains

    schema = sc.load("cartpole-swingup").scenario.schema()
    for name, spec in GAIN_RANGES.items():
        param = schema[f"swing_{name}"]
        assert param.doc.startswith(spec.doc) and param.low == spec.low
        assert param.low_open == spec.low_open
        with pytest.raises(ValueError, match=name):
            SwingUpGains(**{name: spec.low - 1.0})
    with pytest.raises(ValueError, match=r"accel_fraction must lie in \[0.01, 1\]"):
        SwingUpGains(accel_fraction=0.005)
    with pytest.raises(ValueError, match=r"swing_accel_fraction must lie in \[0.01, 1\]"):
        sc.load("cartpole-swingup", {"swing_accel_fraction": 0.005})


@pytest.mark.parametrize("name", ["long-geared-rk4", "hanging-at-zero-damped"])
def test_the_recorded_force_is_the_force_on_the_slider_in_newtons(name):
    """Gear 10, ctrl in [-1, 1]: the slider feels 10 N per unit of ctrl, and the force is
    recorded as that, not as the actuator's scalar force before its gear."""
    model = FOREIGN[name]
    geometry = read_cartpole(model, **NAMES)
    assert abs(model.actuator_gear[geometry.actuator, 0]) == 10.0
    policy = make_policy(model, "swingup", control_period=0.01, **NAMES)
    qpos, qvel = hanging_state(model, geometry, np.random.default_rng(0))
    out = run_policy(model, policy, duration=1.0, qpos0=qpos, qvel0=qvel)
    ctrl = out["ctrl"][:, geometry.actuator]
    np.testing.assert_allclose(out["force"], geometry.newton_per_ctrl * ctrl, atol=1e-9)
    assert 9.0 < np.abs(out["force"]).max() <= geometry.force_limit + 1e-9  # the pump's push
