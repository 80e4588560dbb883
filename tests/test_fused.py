"""The compiled closed loop of the analytic plants follows the Python loop."""

import numpy as np
import pytest

from smcsim import scenarios as sc
from smcsim.controllers import CONTROLLERS
from smcsim.engine import simulate
from smcsim.result import Status


def both(name, controller, overrides, batch=None, n=1):
    config = sc.load(name, overrides)
    setup = sc.build(config, controller, n=n, batch=batch)
    fast = simulate(setup.plant, setup.controller, x0=setup.x0, compiled=True, **setup.kwargs)
    slow = simulate(setup.plant, setup.controller, x0=setup.x0, compiled=False, **setup.kwargs)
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
    assert fast.status == slow.status
    for field in ("state", "sliding", "control", "control_eq", "control_sw", "applied"):
        np.testing.assert_allclose(
            getattr(fast, field), getattr(slow, field), rtol=1e-9, atol=1e-9, err_msg=field
        )
    np.testing.assert_allclose(fast.disturbance, slow.disturbance, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("law", ["constant", "exponential", "power", "power-exponential"])
@pytest.mark.parametrize("switching", ["sign", "sat"])
def test_every_reaching_law_compiles_alike(law, switching):
    fast, slow = both(
        "vdp-track", "pid-smc", {"duration": 3.0, "reaching_law": law, "switching": switching}
    )
    np.testing.assert_allclose(fast.state, slow.state, rtol=1e-9, atol=1e-9)


def test_compiled_divergence_matches_python():
    # a non-finite command diverges at once; the other run goes on in both loops
    fast, slow = both(
        "vdp-track",
        "pid-smc",
        {"duration": 2.0},
        batch={"true_damping": np.array([3.0, 3e5]), "kd": np.array([0.8, 0.8])},
        n=2,
    )
    assert fast.status == slow.status
    assert fast.status[0] == Status.OK
    np.testing.assert_array_equal(fast.valid_samples, slow.valid_samples)


@pytest.mark.parametrize("controller", list(CONTROLLERS))
def test_compiled_law_on_the_mujoco_plant_equals_the_python_law(controller):
    fast, slow = both("cartpole-balance", controller, {"duration": 2.0, "true_pole_mass": 0.12})
    assert fast.status == slow.status
    for field in ("state", "sliding", "control", "applied"):
        np.testing.assert_allclose(
            getattr(fast, field), getattr(slow, field), rtol=1e-9, atol=1e-9, err_msg=field
        )


def test_compiled_cartpole_model_matches_numpy():
    from smcsim.plants.cartpole import CartPoleNominal, CartPoleParams

    rng = np.random.default_rng(3)
    nominal = CartPoleNominal(CartPoleParams(hinge_damping=0.01))
    y, y_dot = rng.uniform(-3, 3, 50), rng.uniform(-5, 5, 50)
    f, g = nominal.affine(0.0, y, y_dot)
    q = nominal.row_params(50)
    rows = np.array([nominal.affine_row(y[i], y_dot[i], q[i]) for i in range(50)])
    np.testing.assert_allclose(rows[:, 0], f, rtol=1e-12)
    np.testing.assert_allclose(rows[:, 1], g, rtol=1e-12)


def test_compiled_insists_on_a_library_law():
    config = sc.load("cartpole-swingup", {"duration": 0.1})
    setup = sc.build(config, "swingup")
    with pytest.raises(ValueError, match="no compiled form"):
        simulate(setup.plant, setup.controller, x0=setup.x0, compiled=True, **setup.kwargs)
