"""Named mismatch envelopes: ``--vary`` specs and loop settings that the README's findings,
the benchmarks and the tests share."""

from __future__ import annotations

from types import MappingProxyType

__all__ = [
    "BALANCE_ENVELOPE",
    "CARTPOLE_ENVELOPE",
    "CARTPOLE_SENSOR_NOISE",
    "WIDE_CARTPOLE_ENVELOPE",
    "WIDE_CARTPOLE_SENSOR_NOISE",
]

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

# the balance's robust-tuning envelope: cart and pole mass x[0.7, 1.3], centre of mass
# x[0.85, 1.15], a control delay of 0 or 1 period
BALANCE_ENVELOPE = (
    "true_cart_mass=*0.7:1.3",
    "true_pole_mass=*0.7:1.3",
    "true_pole_com=*0.85:1.15",
    "delay_periods=0:1",
)
# a wider cart-pole envelope: masses and inertia x[0.5, 1.5], centre of mass x[0.8, 1.2],
# hinge damping up to 0.02 N m s/rad, slider friction up to 1 N, motor gain x[0.8, 1.2]
# and 0 - 2 periods of delay
WIDE_CARTPOLE_ENVELOPE = (
    "true_pole_mass=*0.5:1.5",
    "true_pole_com=*0.8:1.2",
    "true_pole_inertia=*0.5:1.5",
    "true_cart_mass=*0.5:1.5",
    "true_hinge_damping=0:0.02",
    "true_slider_friction=0:1",
    "true_motor_gain=0.8:1.2",
    "delay_periods=0:2",
)
# and twice the sensor noise of CARTPOLE_SENSOR_NOISE
WIDE_CARTPOLE_SENSOR_NOISE = MappingProxyType({k: 2 * v for k, v in CARTPOLE_SENSOR_NOISE.items()})
