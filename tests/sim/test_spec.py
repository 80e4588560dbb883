"""One typed path from a scenario to a simulation: the spec checks each fact once."""

from __future__ import annotations

import numpy as np
import pytest

from smcsim import scenarios as sc
from smcsim.control.controllers import build_controller
from smcsim.plants.base import AnalyticPlant, Plant
from smcsim.plants.mujoco_cartpole import MujocoCartPole
from smcsim.plants.vdp import VanDerPolPlant
from smcsim.sim.engine import simulate
from smcsim.sim.references import Sine
from smcsim.sim.spec import SimSpec


def test_a_controller_built_for_another_period_is_refused_naming_both():
    setup = sc.build(sc.load("vdp-track", {"duration": 1.0}), "pid-smc")
    other = build_controller(
        "pid-smc",
        model=setup.spec.nominal,
        gains=sc.core.gains_of(sc.load("vdp-track").values, {}, 1),
        control_period=0.02,
        input_sign=1.0,
    )
    with pytest.raises(ValueError, match=r"built for a control period of 0\.02 s .* at 0\.01 s"):
        simulate(setup.spec, other)
    assert simulate(setup.spec, setup.controller).status[0].value == "ok"


@pytest.mark.parametrize("width", [1, 3])
def test_a_spec_with_the_wrong_state_width_is_refused(width):
    with pytest.raises(ValueError, match=r"x0 must have shape \(n, 2\) for states x1, x2"):
        SimSpec(
            VanDerPolPlant(),
            x0=np.zeros((4, width)),
            duration=1.0,
            control_period=0.01,
            physics_step=0.001,
            reference=Sine(0.1),
        )


def test_simulate_takes_only_a_spec():
    setup = sc.build(sc.load("vdp-track", {"duration": 1.0}), "pid")
    with pytest.raises(TypeError, match="spec must be a SimSpec"):
        simulate(setup.spec.plant, setup.controller)


def test_every_plant_implements_the_protocol():
    cart = sc.build(sc.load("cartpole-balance", {"duration": 0.1}), "pid").spec.plant
    assert isinstance(cart, MujocoCartPole) and isinstance(cart, Plant) and cart.kernel is None
    for name in ("tank-leak", "vdp-track"):
        plant = sc.build(sc.load(name, {"duration": 1.0}), "pid").spec.plant
        assert isinstance(plant, AnalyticPlant) and isinstance(plant, Plant)
        assert plant.kernel is not None
