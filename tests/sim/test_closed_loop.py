"""The closed loop realises the reaching law; batches equal loops; failures are contained."""

from dataclasses import dataclass

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from smcsim import scenarios as sc
from smcsim.control.controllers import ControlOutput, SlidingModeController
from smcsim.plants.tank import TankParams, TankPlant
from smcsim.result import Status
from smcsim.sim import references
from smcsim.sim.engine import simulate
from smcsim.sim.references import Constant, Sine, Steps
from smcsim.sim.spec import SimSpec

K, KSC, ALPHA, PHI = 35.0, 1.5, 0.5, 0.5


def reaching_solution(s0: float, t: np.ndarray) -> np.ndarray:
    def rhs(_t, s):
        return -K * s - KSC * np.abs(s) ** ALPHA * np.clip(s / PHI, -1, 1)

    sol = solve_ivp(rhs, (0, t[-1]), [s0], t_eval=t, rtol=1e-11, atol=1e-12, method="LSODA")
    return sol.y[0]


@dataclass(frozen=True)
class PaperSign:
    """Eq. 29 as printed: the same law with the leading minus sign."""

    inner: SlidingModeController
    mode_names = ("control",)
    needs_plant_state = False

    @property
    def boundary_layer(self):
        return self.inner.boundary_layer

    @property
    def control_period(self):
        return self.inner.control_period

    def init(self, n):
        return self.inner.init(n)

    def step(self, state, t, y, y_dot, ref):
        out, new = self.inner.step(state, t, y, y_dot, ref)
        return ControlOutput(-out.u, -out.u_eq, -out.u_sw, out.s), new


def _vdp_sliding(period: float, paper_sign: bool = False) -> tuple[np.ndarray, np.ndarray]:
    config = sc.load(
        "vdp-track",
        {
            "dist": "none",
            "duration": 0.3,
            "control_period": period,
            "physics_step": period,
            "k": K,
            "ksc": KSC,
            "alpha": ALPHA,
            "phi": PHI,
        },
    )
    setup = sc.build(config, "pid-smc")
    ctrl = PaperSign(setup.controller) if paper_sign else setup.controller
    result = simulate(setup.spec, ctrl)
    return result.time, result.sliding[0]


def test_pid_smc_realises_the_reaching_law_to_integration_accuracy():
    devs = []
    for period in (1e-3, 2.5e-4):
        t, s = _vdp_sliding(period)
        ok = np.isfinite(s)
        devs.append(np.max(np.abs(s[ok] - reaching_solution(s[0], t[ok]))) / abs(s[0]))
    assert devs[0] < 0.02
    # first order in the control period (zero-order hold): a 4x shorter period, ~4x smaller
    assert 2.5 < devs[0] / devs[1] < 6.5


def test_the_printed_sign_fails_the_same_check():
    t, s = _vdp_sliding(1e-3, paper_sign=True)
    ok = np.isfinite(s)
    dev = np.max(np.abs(s[ok] - reaching_solution(s[0], t[ok]))) / abs(s[0])
    assert dev > 0.5


def test_reaching_law_realised_on_the_mujoco_cartpole():
    config = sc.load(
        "cartpole-balance",
        {
            "dist": "none",
            "duration": 0.3,
            "integrator": "RK4",
            "control_period": 0.001,
            "alpha": ALPHA,
            "phi": PHI,
        },
    )
    result = sc.run(config, "pid-smc")
    s = result.sliding[0]
    dev = np.max(np.abs(s - reaching_solution(s[0], result.time))) / abs(s[0])
    assert result.status[0] == Status.OK
    assert dev < 0.03


def test_mujoco_batch_is_bit_identical_to_single_runs():
    config = sc.load("cartpole-balance", {"duration": 1.0, "noise_std": 0.0})
    gains = {
        "kp": np.array([105.0, 60.0, 150.0]),
        "k": np.array([35.0, 10.0, 50.0]),
        "theta0": np.array([0.2, -0.1, 0.3]),
        "true_pole_mass": np.array([0.1, 0.12, 0.08]),
    }
    batch = sc.run(config, "pid-smc", n=3, batch=gains)
    for i in range(3):
        single = sc.run(config, "pid-smc", n=1, batch={k: v[i : i + 1] for k, v in gains.items()})
        np.testing.assert_array_equal(batch.state[i], single.state[0])
        np.testing.assert_array_equal(batch.control[i], single.control[0])


@pytest.mark.parametrize("name", ["vdp-track", "tank-leak"])
def test_analytic_batch_equals_single_runs(name):
    config = sc.load(name, {"duration": 20.0})
    key = "x10" if name == "vdp-track" else "level0"
    batch_vals = {
        "kp": np.array([105.0, 80.0]),
        key: np.array([0.05, 0.02] if key == "x10" else [20.0, 25.0]),
    }
    batch = sc.run(config, "pid-smc", n=2, batch=batch_vals)
    for i in range(2):
        single = sc.run(
            config, "pid-smc", n=1, batch={k: v[i : i + 1] for k, v in batch_vals.items()}
        )
        np.testing.assert_allclose(batch.state[i], single.state[0], rtol=0, atol=1e-12)


def test_a_diverging_run_is_marked_and_keeps_its_data_while_others_go_on():
    # theta0 = 1.5 rad sits next to the singularity g(pi/2) = 0: the law blows up there
    config = sc.load("cartpole-balance", {"duration": 2.0})
    thetas = np.array([0.2, 1.5707963, 0.1])
    result = sc.run(config, "pid-smc", n=3, batch={"theta0": thetas})
    assert result.status[0] == Status.OK and result.status[2] == Status.OK
    assert result.status[1] == Status.DIVERGED
    nv = result.valid_samples[1]
    assert 0 < nv < result.time.size
    assert np.all(np.isfinite(result.state[1, :nv]))
    assert np.all(np.isnan(result.state[1, nv:]))
    single = sc.run(config, "pid-smc", n=1, batch={"theta0": thetas[2:]})
    np.testing.assert_array_equal(result.state[2], single.state[0])


def test_cart_leaving_a_finite_track_is_reported():
    config = sc.load("cartpole-balance", {"track_limit": 0.5, "duration": 5.0})
    result = sc.run(config, "pid-smc")
    assert result.status[0] == Status.LEFT_TRACK
    nv = result.valid_samples[0]
    assert np.nanmax(np.abs(result.state[0, :nv, 0])) <= 0.5 + 1e-6


def test_actuator_limit_and_zero_order_hold():
    config = sc.load("cartpole-balance", {"force_limit": 5.0, "duration": 1.0})
    result = sc.run(config, "pid-smc")
    assert np.nanmax(np.abs(result.applied)) <= 5.0
    assert np.nanmax(np.abs(result.control)) > 5.0  # the command itself went beyond


def test_control_period_must_be_a_multiple_of_the_physics_step():
    with pytest.raises(ValueError, match="integer multiple"):
        sc.load("cartpole-balance", {"control_period": 0.0105})
    from smcsim.plants.vdp import VanDerPolPlant

    with pytest.raises(ValueError, match="integer multiple"):
        SimSpec(
            VanDerPolPlant(),
            x0=np.zeros((1, 2)),
            duration=1.0,
            control_period=0.01,
            physics_step=0.003,
            reference=Sine(0.1),
        )


def test_tank_steady_level_matches_closed_form():
    params = TankParams()
    plant = TankPlant(params)
    inflow = np.array([100.0, 250.0, 380.0])
    level = np.full((3, 1), 10.0)
    h = 0.05
    for k in range(0, 200_000, 1000):  # 10,000 s of constant inflow
        level = plant.advance(level, inflow, np.zeros((3, 1000)), k, h)
    np.testing.assert_allclose(level[:, 0], params.steady_level(inflow), rtol=1e-6)
    assert params.steady_level(400.0) == pytest.approx((400 / 55) ** 2)


def test_tank_level_stays_between_floor_and_rim():
    plant = TankPlant(TankParams())
    low = plant.advance(np.array([[2.0]]), np.array([0.0]), np.zeros((1, 20000)), 0, 0.01)
    high = plant.advance(np.array([[60.0]]), np.array([400.0]), np.zeros((1, 1000)), 0, 0.01)
    assert low[0, 0] >= TankParams().level_floor_cm
    assert high[0, 0] <= 70.0
    leaky = TankPlant(TankParams(), leak_k=20.0, leak_time_s=0.0)
    level = leaky.advance(np.array([[30.0]]), np.array([300.0]), np.zeros((1, 100_000)), 0, 0.05)
    assert level[0, 0] == pytest.approx((300 / 75) ** 2, rel=1e-4)


def test_constant_reference_gives_zero_derivatives():
    assert Constant(2.0).sample(3.0) == (2.0, 0.0, 0.0)


class _Ramp:
    """A user's reference with ``sample`` only."""

    def sample(self, t):
        return 2.0 * t, 2.0, 0.0


@pytest.mark.parametrize(
    "reference", [Constant(2.0), Sine(0.1, 1.3, 0.5), Steps((0.0, 0.3), (1.0, 4.0)), _Ramp()]
)
def test_reference_table_is_the_samples(reference):
    time = np.arange(100) * 0.01
    table = references.table(reference, time)
    assert table.shape == (100, 3)
    np.testing.assert_allclose(table, [reference.sample(t) for t in time], rtol=1e-15, atol=0)


def test_mujoco_warnings_mark_only_the_run_that_raised_them():
    from smcsim.plants.mjcf import build_model
    from smcsim.plants.mujoco_cartpole import MujocoCartPole

    # MuJoCo resets a simulation whose qvel or qacc blows up (after a warning)
    for shortcut in (True, False):
        stepper = MujocoCartPole(build_model()).start(np.tile([0, 0.1, 0, 0], (3, 1)), 0.001)
        x = stepper.state()
        d = np.zeros((3, 10)) if shortcut else np.ones((3, 10))
        _, failed = stepper.advance(None, x, np.zeros(3), d, 0)
        assert not failed.any()
        if shortcut:
            stepper.batch.bind("qvel")[1, 1] = 2e10  # beyond mjMAXVAL: bad qvel
        else:
            d[1] = 1e13  # a hinge torque beyond any sense: bad qacc
        _, failed = stepper.advance(None, x, np.zeros(3), d, 10)
        assert failed.tolist() == [False, True, False]


def test_mujoco_runs_left_alone_keep_their_own_disturbance_gains():
    # once a run has ended, the others step as a subset whose per-run parameters (here the
    # pole channel's gain) must follow the live runs each time they change
    from smcsim.plants.cartpole import CartPoleParams, channel_gains
    from smcsim.plants.mjcf import build_model
    from smcsim.plants.mujoco_cartpole import MujocoCartPole

    params = CartPoleParams(pole_mass=np.array([0.1, 0.2, 0.3, 0.4]))
    stepper = MujocoCartPole(build_model(), params=params).start(np.zeros((4, 4)), 0.001)
    theta = np.array([0.1, 0.2, 0.3, 0.4])
    for ids in (np.array([0, 2, 3]), np.array([0, 2, 3]), np.array([2, 3]), np.array([0, 3])):
        picked = stepper._rows(ids)
        want = channel_gains("pole", params, theta, 0.6)[1][ids]
        np.testing.assert_array_equal(channel_gains("pole", picked, theta[ids], 0.6)[1], want)
    assert stepper._rows(None) is stepper.params
