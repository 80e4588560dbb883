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
