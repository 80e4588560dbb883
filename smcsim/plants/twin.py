"""The analytic twin of the MJCF cart-pole: the model's dynamics stepped as MuJoCo's Euler
integrator steps them, compiled, so a cart-pole closed loop can run whole in one compiled
call like the tank's and Van der Pol's.

The twin (:func:`smcsim.kernels.cartpole_step`) has what the MuJoCo plant
(:class:`smcsim.plants.mujoco_cartpole.MujocoCartPole`) has on a frictionless track: the
true masses, inertia, centre of mass and gravity, the slider's and the hinge's viscous
damping (integrated implicitly, as ``mj_Euler`` does), the motor's gain, and the
disturbance channels with their forces taken at each period's start. It has no Coulomb
friction and no joint limit: :meth:`CartPoleTwin.from_model` refuses a model or a plant
with friction, and a run ends before the track's end as on MuJoCo. Its parameters come
from the same MJCF (:func:`smcsim.plants.mjcf.read_cartpole`), so a twin exists for every
model the policy adapter accepts that has the shipped layout. ``tests/plants/test_twin.py``
holds it to MuJoCo.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from smcsim import kernels
from smcsim._validate import check_range
from smcsim.plants.base import AnalyticPlant, named_columns
from smcsim.plants.cartpole import CHANNELS, CartPoleParams, wrap_angle

if TYPE_CHECKING:
    import mujoco

    from smcsim.plants.mujoco_fields import JointMotor

__all__ = ["CartPoleTwin"]


@dataclass(frozen=True)
class CartPoleTwin(AnalyticPlant):
    """The cart-pole of ``params`` (true masses, inertia, centre of mass, gravity, hinge
    damping; each scalar or ``(n,)``), with ``slider_damping`` (N s/m), ``motor_gain`` (the
    force per unit of command), the disturbance ``channel`` and the hinge-to-tip length
    (m, the ``tip`` channel's lever). State ``(n, 4)``: cart position (m), pole angle
    (rad), their velocities; output ``theta``, wrapped to ``(-pi, pi]`` if
    ``wrap_output``."""

    params: CartPoleParams = field(default_factory=CartPoleParams)
    slider_damping: float | np.ndarray = 0.0
    motor_gain: float | np.ndarray = 1.0
    channel: str = "pole"
    tip_length: float = 0.6
    wrap_output: bool = False

    kernel = kernels.CARTPOLE
    state_names = ("cart_position_m", "theta_rad", "cart_velocity_mps", "theta_dot_radps")
    output_index = 1
    velocity_index = 3

    def __post_init__(self) -> None:
        super().__post_init__()
        if not isinstance(self.params, CartPoleParams):
            raise TypeError(f"params must be CartPoleParams, got {type(self.params).__name__}")
        if self.channel not in CHANNELS:
            raise ValueError(
                f"dist_channel must be one of {', '.join(CHANNELS)}, got {self.channel!r}"
            )
        check_range(self.slider_damping, "slider_damping", low=0.0)
        check_range(self.motor_gain, "motor_gain", low=0.0, low_open=True)
        check_range(self.tip_length, "tip_length", low=0.0, low_open=True)

    @classmethod
    def from_model(
        cls,
        model: mujoco.MjModel,
        *,
        params: CartPoleParams | None = None,
        joints: JointMotor | None = None,
        channel: str = "pole",
        wrap_output: bool = False,
    ) -> CartPoleTwin:
        """The twin of a compiled cart-pole model, with the overrides a scenario gives the
        MuJoCo plant (``params``: the true masses; ``joints``: the joints' damping and the
        motor's gain); ``ValueError`` for what the twin does not model (Coulomb friction,
        an integrator other than Euler)."""
        import mujoco

        from smcsim.plants.mjcf import read_cartpole, tip_length

        geometry = read_cartpole(model)
        if model.opt.integrator != mujoco.mjtIntegrator.mjINT_EULER:
            raise ValueError("plant=twin steps as MuJoCo's Euler integrator: use integrator=Euler")
        friction = model.dof_frictionloss
        if joints is not None:
            friction = [
                np.max(v) if v is not None else 0.0
                for v in (joints.slider_friction, joints.hinge_friction)
            ]
        if np.any(np.asarray(friction) > 0):
            raise ValueError(
                "plant=twin models no Coulomb friction (slider or hinge): leave the "
                "frictions at 0 or use plant=mujoco"
            )
        truth = params if params is not None else geometry.params
        hinge = getattr(joints, "hinge_damping", None)
        if hinge is not None:
            truth = CartPoleParams(
                truth.cart_mass,
                truth.pole_mass,
                truth.pole_inertia,
                truth.pole_com,
                truth.gravity,
                hinge,
            )
        slider = getattr(joints, "slider_damping", None)
        gain = getattr(joints, "motor_gain", None)
        return cls(
            truth,
            slider_damping=geometry.slider_damping if slider is None else slider,
            motor_gain=geometry.newton_per_ctrl * (1.0 if gain is None else gain),
            channel=channel,
            tip_length=tip_length(model, truth),
            wrap_output=wrap_output,
        )

    def output(self, x: np.ndarray) -> np.ndarray:
        theta = x[:, 1]
        return wrap_angle(theta) if self.wrap_output else theta

    def row_params(self, n: int, h: float) -> np.ndarray:
        p = self.params
        return named_columns(
            kernels.PLANT_COLUMNS[self.kernel],
            n,
            **{name: getattr(p, name) for name in kernels.MODEL_COLUMNS[self.kernel]},
            slider_damping=self.slider_damping,
            motor_gain=self.motor_gain,
            channel=kernels.CHANNEL_CODES[self.channel],
            tip_length=self.tip_length,
            slider_per_d=0.0,  # set by the kernel at each period's start
            hinge_per_d=0.0,
        )
