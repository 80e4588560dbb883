"""Reaching laws, switching functions and surfaces: closed forms and input validation."""

import numpy as np
import pytest

from smcsim.control.controllers import build_controller
from smcsim.control.laws import (
    ConstantRate,
    Exponential,
    PowerRate,
    PowerRateExponential,
    Saturation,
    Sign,
    SlidingSurface,
    make_reaching_law,
)
from smcsim.plants.vdp import VanDerPolNominal

S = np.array([-4.0, -0.1, 0.0, 0.25, 9.0])


def test_reaching_laws_closed_forms():
    np.testing.assert_allclose(ConstantRate(2.0)(S), -2.0 * np.sign(S))
    np.testing.assert_allclose(Exponential(3.0, 2.0)(S), -3.0 * S - 2.0 * np.sign(S))
    np.testing.assert_allclose(PowerRate(1.5, 0.5)(S), -1.5 * np.abs(S) ** 0.5 * np.sign(S))
    sat = Saturation(0.5)
    np.testing.assert_allclose(
        PowerRateExponential(35.0, 1.5, 0.5, sat)(S),
        -35.0 * S - 1.5 * np.abs(S) ** 0.5 * np.clip(S / 0.5, -1, 1),
    )


def test_every_law_points_towards_the_surface():
    for name in ("constant", "exponential", "power", "power-exponential"):
        for switching in (Sign(), Saturation(0.3)):
            law = make_reaching_law(name, k=2.0, ksc=1.0, alpha=0.7, switching=switching)
            r = law(S)
            assert np.all(S * r <= 0), name
            assert np.all(r[S != 0] != 0), name


def test_saturation_is_linear_inside_the_boundary_layer():
    sat = Saturation(0.5)
    np.testing.assert_allclose(sat(np.array([-0.25, 0.1, 0.5, 3.0])), [-0.5, 0.2, 1.0, 1.0])


def test_paper_gains_give_the_documented_surface_poles():
    poles = np.sort(SlidingSurface(kp=105, ki=4, kd=0.8).poles().real)
    np.testing.assert_allclose(poles, [-131.21, -0.0381], rtol=2e-3)


def test_gains_may_be_batched():
    law = PowerRateExponential(np.array([1.0, 2.0]), 1.0, 0.5, Saturation(np.array([0.1, 1.0])))
    out = law(np.array([0.05, 0.5]))
    np.testing.assert_allclose(out, [-0.05 - 0.05**0.5 * 0.5, -1.0 - 0.5**0.5 * 0.5])


@pytest.mark.parametrize(
    ("make", "field", "allowed"),
    [
        (lambda: SlidingSurface(kp=105, ki=4, kd=0.0), "kd", r"\(0, inf\)"),
        (lambda: SlidingSurface(kp=105, ki=4, kd=-0.8), "kd", r"\(0, inf\)"),
        (lambda: SlidingSurface(kp=-1, ki=4, kd=0.8), "kp", r"\(0, inf\)"),
        (lambda: SlidingSurface(kp=105, ki=-4, kd=0.8), "ki", r"\[0, inf\)"),
        (lambda: Exponential(-1.0, 1.0), "k", r"\[0, inf\)"),
        (lambda: ConstantRate(-1.0), "ksc", r"\[0, inf\)"),
        (lambda: PowerRate(1.0, 2.5), "alpha", r"\[0, 2\]"),
        (lambda: PowerRateExponential(1.0, 1.0, -0.1), "alpha", r"\[0, 2\]"),
        (lambda: Saturation(0.0), "phi", r"\(0, inf\)"),
        (lambda: SlidingSurface(kp=np.array([1.0, -1.0]), ki=0, kd=1), "kp", r"\(0, inf\)"),
    ],
)
def test_invalid_gains_raise_naming_field_and_range(make, field, allowed):
    with pytest.raises(ValueError, match=rf"^{field} must lie in {allowed}"):
        make()


def test_build_controller_validates_before_running():
    gains = dict(kp=105.0, ki=4.0, kd=0.8, k=35.0, ksc=1.5, alpha=3.0, phi=0.5, lam=10.0)
    with pytest.raises(ValueError, match="alpha"):
        build_controller(
            "pid-smc", model=VanDerPolNominal(), gains=gains, control_period=0.01, input_sign=1.0
        )
    with pytest.raises(ValueError, match="controller must be one of"):
        build_controller(
            "mpc", model=VanDerPolNominal(), gains=gains, control_period=0.01, input_sign=1.0
        )
    with pytest.raises(ValueError, match="gains for lqr lack lqr_r"):
        build_controller(
            "lqr", model=VanDerPolNominal(), gains=gains, control_period=0.01, input_sign=1.0
        )
