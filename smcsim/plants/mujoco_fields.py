"""What a scenario may set on the MuJoCo cart-pole, importable without loading MuJoCo:
the integrator names and the true plant's per-run joint and motor values.

Scenarios declare their parameters from these when :mod:`smcsim.scenarios` is imported;
MuJoCo itself is loaded only by the modules that build or step a model
(:mod:`smcsim.plants.mjcf`, :mod:`smcsim.plants.mujoco_cartpole`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import mujoco
    from mujoco.batch import Batch

__all__ = ["INTEGRATOR_NAMES", "JOINT_MOTOR_FIELDS", "JointMotor"]

# MuJoCo integrators a scenario may choose (``mjINT_EULER``, ``mjINT_RK4``,
# ``mjINT_IMPLICITFAST``; :data:`smcsim.plants.mjcf.INTEGRATORS` maps them)
INTEGRATOR_NAMES = ("Euler", "RK4", "implicitfast")


@dataclass(frozen=True)
class JointMotor:
    """Per-run values of the true plant's joints and motor, written into each simulation's
    compiled model (``mujoco.batch.Batch.expand``); ``None`` keeps the model's.

    Damping in N s/m (slider) and N m s/rad (hinge), Coulomb friction (``frictionloss``) in
    N and N m, ``motor_gain`` a factor on the actuator's gain, ``force_limit`` the motor's
    ``ctrlrange`` (N) and ``track_limit`` the slider's range (m), each ``(n,)`` or scalar.
    The model must already limit the motor or the slider for the last two to act.
    """

    slider_damping: np.ndarray | None = None
    hinge_damping: np.ndarray | None = None
    slider_friction: np.ndarray | None = None
    hinge_friction: np.ndarray | None = None
    motor_gain: np.ndarray | None = None
    force_limit: np.ndarray | None = None
    track_limit: np.ndarray | None = None

    def apply(
        self, batch: Batch, model: mujoco.MjModel, n: int, rows: np.ndarray | None = None
    ) -> None:
        """Write the values into ``batch``'s per-simulation model fields: of all its ``n``
        simulations, or of the ``n`` simulations ``rows``."""
        at = slice(None) if rows is None else rows
        dofs = {
            "slider": int(model.joint("slider").dofadr[0]),
            "hinge": int(model.joint("hinge").dofadr[0]),
        }
        for joint, dof in dofs.items():
            for attr, name in (("damping", "dof_damping"), ("friction", "dof_frictionloss")):
                value = getattr(self, f"{joint}_{attr}")
                if value is not None:
                    batch.expand(name)[at, dof] = np.broadcast_to(value, (n,))
        if self.motor_gain is not None:
            gain = batch.expand("actuator_gainprm")
            gain[at, 0, 0] = model.actuator_gainprm[0, 0] * np.broadcast_to(self.motor_gain, (n,))
        if self.force_limit is not None:
            if not model.actuator_ctrllimited[0]:
                raise ValueError("a per-run force limit needs a model whose motor is limited")
            limit = np.broadcast_to(self.force_limit, (n,))
            batch.expand("actuator_ctrlrange")[at, 0, :] = np.stack([-limit, limit], axis=1)
        if self.track_limit is not None:
            slider = model.joint("slider").id
            if not model.jnt_limited[slider]:
                raise ValueError("a per-run track limit needs a model whose slider is limited")
            limit = np.broadcast_to(self.track_limit, (n,))
            batch.expand("jnt_range")[at, slider, :] = np.stack([-limit, limit], axis=1)


JOINT_MOTOR_FIELDS = tuple(f for f in JointMotor.__dataclass_fields__)
