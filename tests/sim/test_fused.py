"""The compiled closed loop of the analytic plants follows the Python loop."""

import dataclasses
import os

import numpy as np
import pytest

from smcsim import kernels
from smcsim import scenarios as sc
from smcsim.control.controllers import CONTROLLERS
from smcsim.result import SIGNALS, Status
from smcsim.sim import fused
from smcsim.sim.engine import simulate

COMPARED = ("state", *SIGNALS, "mode", "valid_samples")


def assert_same_trajectories(fast, slow, rtol=1e-9):
    """Every recorded signal, the mode and the valid samples agree (NaN where both are)."""
    assert fast.status == slow.status
    for field in COMPARED:
        np.testing.assert_allclose(
            getattr(fast, field), getattr(slow, field), rtol=rtol, atol=rtol, err_msg=field
        )


def both(name, controller, overrides, batch=None, n=1):
    config = sc.load(name, overrides)
    setup = sc.build(config, controller, n=n, batch=batch)
    fast = simulate(setup.spec, setup.controller, compiled=True)
    slow = simulate(setup.spec, setup.controller, compiled=False)
    return fast, slow


@pytest.mark.parametrize("controller", list(CONTROLLERS))
@pytest.mark.parametrize(
    ("name", "overrides"),
    [
        ("vdp-track", {"duration": 5.0, "noise_std": 1.0}),
        ("tank-leak", {"duration": 120.0, "leak_time": 60.0, "ref_times": "0,30"}),
    ],
)
def test_compiled_equals_python_loop(name, overrides, controller):
    fast, slow = both(name, controller, overrides)
    assert_same_trajectories(fast, slow)
    np.testing.assert_allclose(fast.disturbance, slow.disturbance, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("law", ["constant", "exponential", "power", "power-exponential"])
@pytest.mark.parametrize("switching", ["sign", "sat"])
def test_every_reaching_law_compiles_alike(law, switching):
    fast, slow = both(
        "vdp-track", "pid-smc", {"duration": 3.0, "reaching_law": law, "switching": switching}
    )
    assert_same_trajectories(fast, slow)


@pytest.mark.parametrize("law", ["super-twisting", "discrete"])
@pytest.mark.parametrize("controller", ["smc", "pid-smc"])
@pytest.mark.parametrize(
    ("name", "overrides"),
    [
        ("vdp-track", {"duration": 3.0}),
        # the tank's actuator limit holds the super-twisting state as it holds z
        ("tank-leak", {"duration": 120.0, "leak_time": 60.0, "ref_times": "0,30"}),
    ],
)
def test_super_twisting_and_discrete_laws_compile_alike(name, overrides, controller, law):
    fast, slow = both(name, controller, {**overrides, "reaching_law": law})
    assert_same_trajectories(fast, slow)
    assert fast.status[0] == Status.OK


def test_compiled_divergence_matches_python():
    # a non-finite command diverges at once; the other run goes on in both loops
    fast, slow = both(
        "vdp-track",
        "pid-smc",
        {"duration": 2.0},
        batch={"true_damping": np.array([3.0, 3e5]), "kd": np.array([0.8, 0.8])},
        n=2,
    )
    assert fast.status == slow.status == (Status.OK, Status.DIVERGED)
    assert fast.valid_samples[0] == fast.time.size  # the healthy run went on to the end
    assert fast.valid_samples[1] < fast.time.size  # the other really diverged, early
    assert np.isnan(fast.state[1, fast.valid_samples[1] :]).all()
    assert_same_trajectories(fast, slow)


@pytest.mark.parametrize("controller", [c for c in CONTROLLERS if c != "lqr"])
def test_compiled_law_on_the_mujoco_plant_equals_the_python_law(controller):
    fast, slow = both("cartpole-balance", controller, {"duration": 2.0, "true_pole_mass": 0.12})
    assert_same_trajectories(fast, slow)


def test_the_cartpole_lqr_has_no_compiled_form_and_says_so():
    """Its law is one matrix product a period (no model calls to compile): it runs in
    numpy, and insisting on a compiled law is a clear error."""
    setup = sc.build(sc.load("cartpole-balance", {"duration": 0.5}), "lqr")
    assert not fused.compilable(setup.controller)
    with pytest.raises(ValueError, match="no compiled form"):
        simulate(setup.spec, setup.controller, compiled=True)
    assert simulate(setup.spec, setup.controller).status[0].value == "ok"


def test_compiled_cartpole_model_matches_numpy():
    from smcsim.plants.cartpole import CartPoleNominal, CartPoleParams

    rng = np.random.default_rng(3)
    nominal = CartPoleNominal(CartPoleParams(hinge_damping=0.01))
    y, y_dot = rng.uniform(-3, 3, 50), rng.uniform(-5, 5, 50)
    f, g = nominal.affine(0.0, y, y_dot)
    # the module docstring's equations with hinge damping b: theta'' = (num - (M+m) b w) / D
    p = nominal.params
    big, ml = p.cart_mass + p.pole_mass, p.pole_mass * p.pole_com
    den = big * (p.pole_inertia + p.pole_mass * p.pole_com**2) - (ml * np.cos(y)) ** 2
    num = big * ml * p.gravity * np.sin(y) - ml**2 * y_dot**2 * np.sin(y) * np.cos(y)
    np.testing.assert_allclose(f, (num - big * 0.01 * y_dot) / den, rtol=1e-12)
    np.testing.assert_allclose(g, -ml * np.cos(y) / den, rtol=1e-12)
    f0, g0 = nominal.affine(0.0, 0.3, 1.0)  # a scalar gives 0-d arrays
    assert f0.shape == g0.shape == ()


def test_compiled_insists_on_a_library_law():
    config = sc.load("vdp-track", {"duration": 0.1, "delay_periods": 2, "delay_comp": "on"})
    setup = sc.build(config, "pid-smc")  # the delay-compensating wrapper has no compiled form
    with pytest.raises(ValueError, match="no compiled form"):
        simulate(setup.spec, setup.controller, compiled=True)
    swing = sc.build(sc.load("cartpole-swingup", {"duration": 0.1}), "swingup")
    simulate(swing.spec, swing.controller, compiled=True)  # the swing-up has one


def _with_threads(setup, nthread):
    return dataclasses.replace(
        setup.spec, plant=dataclasses.replace(setup.spec.plant, nthread=nthread)
    )


@pytest.mark.parametrize("name", ["vdp-track", "tank-leak"])
def test_threads_share_a_batch_without_changing_a_bit(name):
    # blocks of runs stepped side by side give the one-thread result exactly, a diverged
    # run included (on the oscillator kd 1e-9 makes the equivalent control blow up)
    config = sc.load(name, {"duration": 3.0 if name == "vdp-track" else 60.0})
    kd = np.where(np.arange(7) == 3, 1e-9, config["kd"])
    setup = sc.build(config, "pid-smc", n=7, batch={"kd": kd, "kp": np.linspace(5, 300, 7)})
    one = simulate(_with_threads(setup, 1), setup.controller)
    assert one.status[0] is Status.OK
    assert (one.status[3] is Status.DIVERGED) == (name == "vdp-track")
    for nthread in (2, 3, 7):
        many = simulate(_with_threads(setup, nthread), setup.controller)
        assert many.status == one.status
        for field in COMPARED:
            np.testing.assert_array_equal(getattr(many, field), getattr(one, field), field)


def test_runs_that_end_give_up_their_slots_without_moving_the_others_a_bit():
    # runs diverging at different times (tiny kd) and runs stopped by a rule leave their
    # slots mid-run; every other run equals itself simulated alone, bit for bit
    config = sc.load("vdp-track", {"duration": 4.0})
    n = 10
    kd = np.where(np.isin(np.arange(n), (0, 4, 5, 8)), np.geomspace(1e-9, 1e-6, n), 1.0)
    kp = np.linspace(5, 300, n)
    mu = np.linspace(1.5, 6.0, n)  # each run's own plant (the model keeps mu = 3)
    setup = sc.build(config, "pid-smc", n=n, batch={"kd": kd, "kp": kp, "true_damping": mu})

    def stop(k0, k1, signals, alive):
        return np.isin(np.arange(n), (2, 6)) & (k0 >= 100)

    both = simulate(_with_threads(setup, 2), setup.controller, stop=stop)
    status = np.array([st.value for st in both.status])
    assert set(np.flatnonzero(status == "stopped")) == {2, 6}
    assert {0, 4, 5, 8} <= set(np.flatnonzero(status == "diverged"))
    assert np.count_nonzero(status == "ok") >= 2
    assert len(set(both.valid_samples[status != "ok"])) > 2  # they end at different times
    for i in range(n):
        row = {"kd": kd[i : i + 1], "kp": kp[i : i + 1], "true_damping": mu[i : i + 1]}
        alone = sc.build(config, "pid-smc", n=1, batch=row)
        one = simulate(alone.spec, alone.controller)
        k = both.valid_samples[i]
        for field in ("state", *SIGNALS):
            np.testing.assert_array_equal(getattr(both, field)[i, :k], getattr(one, field)[0, :k])


def test_a_shared_disturbance_equals_the_same_one_per_run():
    config = sc.load("vdp-track", {"duration": 3.0})
    shared = sc.build(config, "pid-smc", n=4)
    per_run = sc.build(config, "pid-smc", n=4, batch={"dist_amp": np.full(4, config["dist_amp"])})
    a = simulate(shared.spec, shared.controller)
    b = simulate(per_run.spec, per_run.controller)
    for field in COMPARED:
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), field)


def test_the_whole_loop_compiles_once_per_plant():
    # batch sizes, one run (whose transposed inputs are views) and a shared or per-run
    # disturbance all reuse one compiled signature: a second one would double the start-up
    config = sc.load("vdp-track", {"duration": 0.5})
    for n, batch in ((1, None), (3, None), (3, {"dist_amp": np.array([1.0, 2.0, 3.0])})):
        setup = sc.build(config, "pid-smc", n=n, batch=batch)
        simulate(setup.spec, setup.controller)
        simulate(_with_threads(setup, 2), setup.controller)
    assert len(kernels.loop.run_vdp.signatures) == 1


def test_a_law_on_another_plants_model_runs_in_the_python_loop():
    from smcsim.plants.cartpole import CartPoleNominal

    setup = sc.build(sc.load("vdp-track", {"duration": 0.5}), "pid-smc")
    law = dataclasses.replace(setup.controller, model=CartPoleNominal())
    assert fused.supported(setup.spec.plant, setup.controller)
    assert not fused.supported(setup.spec.plant, law)  # the whole loop knows the plant's model
    fast = simulate(setup.spec, law)  # the law compiled per period, the loop in Python
    slow = simulate(setup.spec, law, compiled=False)
    assert_same_trajectories(fast, slow)


def test_analytic_plant_threads_are_checked():
    plant = sc.build(sc.load("vdp-track"), "pid").spec.plant
    for bad in (-1, 1.5, True):
        with pytest.raises(ValueError, match="nthread"):
            dataclasses.replace(plant, nthread=bad)


@pytest.mark.parametrize("n", [8, 120])
def test_chunks_and_progress_leave_the_result_bit_for_bit(n):
    # a noisy disturbance (a random stream per run) and a sine: 8 runs draw the whole
    # run's table at once, 120 runs (past 2e6 sub-step values) chunk by chunk; reporting
    # progress splits the loop into 20 chunks either way
    config = sc.load("vdp-track", {"duration": 20.0, "noise_std": 0.5})
    setup = sc.build(config, "pid-smc", n=n, batch={"kp": np.linspace(20, 300, n)})
    assert (n * setup.spec.nt * setup.spec.nsub > 2_000_000) == (n == 120)
    whole = simulate(setup.spec, setup.controller)
    seen = []
    chunked = simulate(setup.spec, setup.controller, progress=seen.append)
    assert len(seen) == 20 and seen[-1] == 1.0
    assert chunked.status == whole.status
    for field in COMPARED:
        np.testing.assert_array_equal(getattr(chunked, field), getattr(whole, field), field)


def _simulate_in(queue, n):
    setup = sc.build(sc.load("vdp-track", {"duration": 2.0}), "pid-smc", n=n)
    queue.put(simulate(_with_threads(setup, 2), setup.controller).state)


def test_a_forked_process_steps_the_compiled_loop_on_threads_of_its_own():
    # the parent's pool of threads is not in a forked child; the child starts its own
    import multiprocessing

    n = 40
    setup = sc.build(sc.load("vdp-track", {"duration": 2.0}), "pid-smc", n=n)
    here = simulate(_with_threads(setup, 2), setup.controller)  # the parent's pool exists
    context = multiprocessing.get_context("fork")
    queue = context.Queue()
    child = context.Process(target=_simulate_in, args=(queue, n))
    child.start()
    try:
        state = queue.get(timeout=60)  # a child waiting on threads it lacks never answers
        child.join(timeout=30)
    finally:
        child.kill()
    assert child.exitcode == 0
    np.testing.assert_array_equal(state, here.state)


def test_short_chunks_run_on_one_thread_unless_threads_are_asked_for():
    from smcsim.sim.loops import MIN_THREADED_SUBSTEPS, default_threads

    assert default_threads(50, MIN_THREADED_SUBSTEPS // 50 - 1) == 1
    assert default_threads(50, MIN_THREADED_SUBSTEPS // 50 - 1, nthread=3) == 3
    big = default_threads(50, MIN_THREADED_SUBSTEPS)
    assert big == min(os.cpu_count() or 1, 7) and default_threads(8, 10**6) == 1


def test_an_unknown_plant_kind_raises_in_every_kernel_entry():
    one = np.zeros(1)
    with pytest.raises(ValueError, match="unknown nominal model kind"):
        kernels.affine_batch(99, one, one, np.zeros((1, 3)))
    with pytest.raises(ValueError, match="unknown plant kind"):
        kernels.advance_batch(
            99,
            np.zeros((1, 2)),
            one,
            np.zeros((1, 1)),
            np.zeros(1, np.int64),
            1e-3,
            np.zeros((1, 3)),
        )
    with pytest.raises(ValueError, match="no compiled closed loop"):
        kernels.loop._closed_loop(kernels.NO_MODEL)
    f, g = kernels.affine_batch(kernels.NO_MODEL, one, one, np.zeros((1, 1)))
    assert (f[0], g[0]) == (0.0, 1.0)


def test_parameter_rows_are_filled_by_column_name():
    from smcsim.plants.base import named_columns
    from smcsim.plants.tank import TankNominal, TankParams, TankPlant

    params = TankParams()
    rows = TankPlant(params, leak_k=2.0, leak_time_s=1.0).row_params(3, 0.01)
    names = kernels.PLANT_COLUMNS[kernels.TANK]
    assert rows.shape == (3, len(names))
    assert rows[0, names.index("leak_k")] == 2.0
    assert rows[0, names.index("leak_step")] == 100.0
    assert rows[0, names.index("level_floor_cm")] == params.level_floor_cm
    model = TankNominal(params).row_params(2)
    assert model[1, kernels.MODEL_COLUMNS[kernels.TANK].index("radius_cm")] == params.radius_cm
    with pytest.raises(ValueError, match=r"missing \['height_cm'\], unknown \['heigth_cm'\]"):
        named_columns(("radius_cm", "height_cm"), 1, radius_cm=1.0, heigth_cm=2.0)


@pytest.mark.parametrize(
    ("name", "controller", "overrides"),
    [
        ("vdp-track", "pid-smc", {"delay_periods": 3}),
        ("tank-leak", "pid-smc", {"delay_periods": 5, "duration": 100.0}),
        ("cartpole-swingup", "swingup", {"delay_periods": 2, "plant": "twin"}),
    ],
)
def test_a_delay_of_whole_periods_runs_in_the_compiled_loop_as_in_the_period_loop(
    monkeypatch, name, controller, overrides
):
    """Per-run delays (one run undelayed): the compiled loop's ring of commands in transit
    gives the period loop's runs, what the plant received included. The period loop runs
    the same compiled law a period at a time, so the two differ only in the ring (the
    compiled law against the Python one is the other tests' subject: a swing-up's 10 s
    amplify a last-bit difference of numpy's and the kernel's transcendentals)."""
    from smcsim.sim import engine

    calls = []
    compiled = engine.run_compiled
    monkeypatch.setattr(engine, "run_compiled", lambda loop: calls.append(1) or compiled(loop))
    batch = {"delay_periods": np.array([overrides["delay_periods"], 0])}
    setup = sc.build(sc.load(name, overrides), controller, n=2, batch=batch)
    whole = simulate(setup.spec, setup.controller)
    assert calls  # the whole loop ran compiled
    calls.clear()
    monkeypatch.setattr(fused, "supported", lambda plant, law: False)
    period = simulate(setup.spec, setup.controller)
    assert not calls  # the period loop
    np.testing.assert_allclose(whole.state, period.state, rtol=0, atol=1e-12)
    np.testing.assert_allclose(whole.applied, period.applied, rtol=0, atol=1e-12)
    assert whole.applied[0, 0] == 0.0 and whole.applied[1, 0] != 0.0  # in transit, or not
    assert whole.status == period.status


@pytest.mark.parametrize(
    ("name", "overrides", "controller"),
    [
        ("vdp-track", {"duration": 4.0, "noise_x1": 0.01, "noise_x2": 0.1}, "pid-smc"),
        ("tank-leak", {"duration": 120.0, "noise_level": 0.2}, "pid-smc"),
        (
            "cartpole-balance-rig",
            {"plant": "twin", "duration": 3.0, "noise_theta": 1e-3, "noise_x_dot": 1e-2},
            "swingup",
        ),
    ],
)
def test_sensor_noise_runs_in_the_whole_compiled_loop_as_in_python(
    name, overrides, controller, monkeypatch
):
    from smcsim.sim import engine

    calls = []
    compiled = engine.run_compiled
    monkeypatch.setattr(engine, "run_compiled", lambda loop: calls.append(1) or compiled(loop))
    setup = sc.build(sc.load(name, overrides), controller, n=3)
    assert setup.spec.sensor_noise is not None
    whole = simulate(setup.spec, setup.controller)
    assert calls  # the whole loop ran compiled
    period = simulate(setup.spec, setup.controller, compiled=False)
    assert_same_trajectories(whole, period)
    # the noise reached the law, not the recorded output
    quiet_config = sc.load(name, {k: v for k, v in overrides.items() if not k.startswith("noise")})
    quiet = simulate(sc.build(quiet_config, controller, n=3).spec, setup.controller)
    assert not np.allclose(whole.control, quiet.control)
    if name != "cartpole-balance-rig":  # (the cart-pole's output is theta, wrapped)
        np.testing.assert_array_equal(whole.output, whole.state[:, :, 0])


@pytest.mark.parametrize(
    "overrides",
    [
        {},  # the 4-state design
        # the cart's integral under the force limit, sensor noise, a delay of a period
        {"lqr_q_x_int": 1.0, "noise_theta": 1e-3, "noise_x": 1e-3, "noise_x_dot": 1e-2},
        {"lqr_q_x_int": 1.0, "delay_periods": 1},
    ],
)
def test_the_cartpole_lqr_runs_in_the_twins_compiled_loop_as_in_python(overrides):
    """The full-state LQR (CartPoleLQR), which reads the cart, has no per-period compiled
    form, yet runs inside the twin's whole compiled loop: the same trajectories as the
    Python loop, its integral on the cart included, on per-run gains."""
    config = sc.load("cartpole-balance-rig", {"plant": "twin", "duration": 4.0, **overrides})
    batch = {"lqr_q_theta": np.array([100.0, 300.0, 1000.0])}
    setup = sc.build(config, "lqr", n=3, batch=batch)
    assert fused.loop_compilable(setup.controller) and not fused.compilable(setup.controller)
    from smcsim.sim import engine

    assert engine.compiles_whole_loop(setup.spec, setup.controller)
    fast = simulate(setup.spec, setup.controller, compiled=True)
    slow = simulate(setup.spec, setup.controller, compiled=False)
    assert_same_trajectories(fast, slow)
    assert all(s == Status.OK for s in fast.status)
    assert np.ptp(fast.applied[:, -1]) > 0  # the runs' gains differ
