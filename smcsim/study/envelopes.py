"""Named mismatch envelopes: ``--vary`` specs and loop settings that the README's findings,
the benchmarks and the tests share."""

from __future__ import annotations

from types import MappingProxyType

__all__ = ["CARTPOLE_ENVELOPE", "CARTPOLE_SENSOR_NOISE"]

# the cart-pole's true plant, each uniform and independent (relative to the nominal
# where starred): masses, inertia and centre of mass, hinge damping (N m s/rad), slider
# Coulomb friction (N), motor gain, and a control delay of 0 or 1 period
CARTPOLE_ENVELOPE = (
    "true_pole_mass=*0.7:1.3",
    "true_pole_com=*0.85:1.15",
    "true_pole_inertia=*0.7:1.3",
    "true_cart_mass=*0.7:1.3",
    "true_hinge_damping=0:0.01",
    "true_slider_friction=0:0.5",
    "true_motor_gain=0.85:1.15",
    "delay_periods=0:1",
)
# sensor noise sigma with it: 1e-3 on each measured position (m, rad), 1e-2 on each rate
CARTPOLE_SENSOR_NOISE = MappingProxyType(
    {"noise_x": 1e-3, "noise_theta": 1e-3, "noise_x_dot": 1e-2, "noise_theta_dot": 1e-2}
)
