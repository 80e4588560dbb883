"""The analytic twin of the MJCF cart-pole: the model's dynamics stepped as MuJoCo's Euler
integrator steps them, compiled, so a cart-pole closed loop can run whole in one compiled
call like the tank's and Van der Pol's.

The twin (:func:`smcsim.kernels.cartpole_step`) has what the MuJoCo plant
(:class:`smcsim.plants.mujoco_cartpole.MujocoCartPole`) has on a frictionless track: the
true masses, inertia, centre of mass and gravity, the slider's and the hinge's viscous
damping (integrated implicitly, as ``mj_Euler`` does), the motor's gain and force
limit, the disturbance channels with their forces taken at each period's start, and the
joints' Coulomb friction as MuJoCo's solver makes it: a soft constraint with the default
``solref`` and ``solimp`` (:func:`smcsim.kernels.cartpole._friction`; a model with other values is
refused). It has no joint limit: a run ends before the track's end, as on MuJoCo. Its
parameters come
from the same MJCF (:func:`smcsim.plants.mjcf.read_cartpole`), so a twin exists for every
model the policy adapter accepts that has the shipped layout. ``tests/plants/test_twin.py``
holds it to MuJoCo.
"""

from __future__ import annotations

import dataclasses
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

__all__ = ["FRICTION_SOLIMP", "FRICTION_SOLREF", "CartPoleTwin"]

# the joint friction's soft constraint the twin makes, MuJoCo's default (the first two
# solimp values enter at zero violation: the impedance 0.9 and dmax 0.95)
FRICTION_SOLREF = (0.02, 1.0)
FRICTION_SOLIMP = (0.9, 0.95)


@dataclass(frozen=True)
class CartPoleTwin(AnalyticPlant):
    """The cart-pole of ``params`` (true masses, inertia, centre of mass, gravity, hinge
    damping; each scalar or ``(n,)``), with ``slider_damping`` (N s/m), ``motor_gain`` (the
    force per unit of command), the disturbance ``channel`` and the hinge-to-tip length
    (m, the ``tip`` channel's lever), the joints' Coulomb friction (N, N m) and the
    motor's ``force_limit`` (in command units, as MuJoCo's ctrlrange). State ``(n, 4)``:
    cart position (m), pole angle (rad), their velocities; output ``theta``, wrapped to
    ``(-pi, pi]`` if ``wrap_output``."""

    params: CartPoleParams = field(default_factory=CartPoleParams)
    slider_damping: float | np.ndarray = 0.0
    motor_gain: float | np.ndarray = 1.0
    channel: str = "pole"
    tip_length: float = 0.6
    wrap_output: bool = False
    slider_friction: float | np.ndarray = 0.0
    hinge_friction: float | np.ndarray = 0.0
    force_limit: float | np.ndarray = np.inf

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
        check_range(self.slider_friction, "slider_friction", low=0.0)
        check_range(self.hinge_friction, "hinge_friction", low=0.0)
        check_range(self.force_limit, "force_limit", low=0.0, low_open=True, allow_inf=True)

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
        MuJoCo plant (``params``: the true masses; ``joints``: the joints' damping and
        friction, the motor's gain and force limit); ``ValueError`` for what the twin does
        not model (an integrator other than Euler, an asymmetric ctrlrange, joint friction
        with other constraint parameters than MuJoCo's defaults)."""
        import mujoco

        from smcsim.plants.mjcf import read_cartpole, tip_length

        geometry = read_cartpole(model)
        if model.opt.integrator != mujoco.mjtIntegrator.mjINT_EULER:
            raise ValueError("plant=twin steps as MuJoCo's Euler integrator: use integrator=Euler")
        if geometry.ctrl_range is not None and geometry.ctrl_range[0] != -geometry.ctrl_range[1]:
            raise ValueError(f"plant=twin needs a symmetric ctrlrange, got {geometry.ctrl_range}")
        dofs = [geometry.slider_dof, geometry.hinge_dof]
        soft = np.allclose(model.dof_solref[dofs], FRICTION_SOLREF) and np.allclose(
            model.dof_solimp[dofs, :2], FRICTION_SOLIMP
        )
        if not soft or model.opt.noslip_iterations:
            raise ValueError(
                "plant=twin makes joint friction as MuJoCo's default soft constraint "
                f"(solref {FRICTION_SOLREF}, solimp {FRICTION_SOLIMP}, no noslip): this model "
                "differs; use plant=mujoco"
            )
        truth = params if params is not None else geometry.params

        def given(name: str, model_value):
            value = None if joints is None else getattr(joints, name)
            return model_value if value is None else value

        hinge = given("hinge_damping", None)
        if hinge is not None:
            truth = dataclasses.replace(truth, hinge_damping=hinge)
        slider_dof, hinge_dof = geometry.slider_dof, geometry.hinge_dof
        own_limit = np.inf if geometry.ctrl_range is None else geometry.ctrl_range[1]
        return cls(
            truth,
            slider_damping=given("slider_damping", geometry.slider_damping),
            motor_gain=geometry.newton_per_ctrl * given("motor_gain", 1.0),
            channel=channel,
            tip_length=tip_length(model, truth),
            wrap_output=wrap_output,
            slider_friction=given("slider_friction", float(model.dof_frictionloss[slider_dof])),
            hinge_friction=given("hinge_friction", float(model.dof_frictionloss[hinge_dof])),
            force_limit=given("force_limit", own_limit),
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
            slider_friction=self.slider_friction,
            hinge_friction=self.hinge_friction,
            force_limit=self.force_limit,
        )
