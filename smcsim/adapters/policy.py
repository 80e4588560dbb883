"""Controllers for any MuJoCo cart-pole: :func:`make_policy` and :func:`run_policy`.

The model is read by :func:`smcsim.plants.mjcf.read_cartpole` (every physical parameter
from the compiled model, and the map from its coordinates to the controllers'); the
adapter here holds the command, converts force to ``ctrl`` and clips it to the range.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from smcsim._validate import check_kind, check_mapping, check_range, substeps
from smcsim.control.controllers import (
    CARTPOLE_LQR_KEYS,
    CHOICE_KEYS,
    CONTROLLERS,
    DEFAULT_GAINS,
    PAPER_GAINS,
    SLIDING_CONTROLLERS,
    build_controller,
    check_gains,
    needed_gains,
)
from smcsim.control.lqr import BALANCE_DESIGNS, MODEL_LQR_KEYS, model_weights
from smcsim.control.prediction import DelayCompensated
from smcsim.control.swingup import SWINGUP_K, SwingUpController, SwingUpGains
from smcsim.plants.cartpole import CartPoleNominal, wrap_angle
from smcsim.plants.mjcf import CartPoleGeometry, read_cartpole

__all__ = [
    "DEFAULT_GAINS",
    "PAPER_GAINS",
    "Policy",
    "make_policy",
    "run_policy",
]

# the cart-pole LQR's weights: the swing-up capture's (one design, as in the scenarios)
LQR_GAINS: dict[str, float] = {
    **dict(zip(CARTPOLE_LQR_KEYS, SwingUpGains().lqr_weights, strict=True)),
    "lqr_r": SwingUpGains().lqr_effort,
}
SWINGUP_BALANCE_GAINS: dict[str, float] = {**DEFAULT_GAINS, **LQR_GAINS, "k": SWINGUP_K}


def _coordinates(name: str, value, size: int, *, batched: bool) -> np.ndarray:
    """``value`` as a float array of ``size`` coordinates (``(size,)``, or ``(n, size)``
    where ``batched``), all finite; else a ``TypeError``/``ValueError`` naming ``name``."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be an array of numbers, got {value!r:.60}") from None
    if arr.ndim not in ((1, 2) if batched else (1,)) or arr.shape[-1] != size:
        shapes = f"({size},) or (n, {size})" if batched else f"({size},)"
        raise ValueError(f"{name} must have shape {shapes} for this model, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} holds a non-finite value (NaN or inf): {arr.tolist()}")
    return arr


class Policy:
    """``policy(t, qpos, qvel) -> ctrl`` for one model; zero-order hold at ``control_period``.

    ``qpos``/``qvel`` may be one state or a batch ``(n, nq)``; ``ctrl`` then has shape
    ``(nu,)`` or ``(n, nu)``, in the actuator's units, inside its ctrlrange. Call
    :meth:`reset` before each episode.
    """

    def __init__(self, geometry: CartPoleGeometry, controller, control_period: float | None):
        self.geometry = geometry
        self.controller = controller
        self.control_period = control_period
        self.reset()

    def reset(self) -> None:
        self._state = None
        self._n = -1
        self._next_time = -math.inf
        self._held: np.ndarray | None = None
        self.mode: np.ndarray | None = None

    def force(self, t: float, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        """Cart force in N, ``(n,)``, without the hold."""
        x = self.geometry.to_state(qpos, qvel)
        if self._state is None or self._n != x.shape[0]:
            self._n = x.shape[0]
            self._state = self.controller.init(self._n)
        theta = wrap_angle(x[:, 1])
        if getattr(self.controller, "needs_plant_state", False):
            out, self._state = self.controller.step(
                self._state, t, theta, x[:, 3], (0.0, 0.0, 0.0), plant_state=x
            )
            self.mode = out.mode
            return out.u
        out, self._state = self.controller.step(self._state, t, theta, x[:, 3], (0.0, 0.0, 0.0))
        force = out.u + self.geometry.slider_damping * x[:, 2]
        limit = self.geometry.force_limit
        return force if limit is None else np.clip(force, -limit, limit)

    def _checked(self, t: float, qpos, qvel) -> tuple[np.ndarray, np.ndarray]:
        """``qpos``, ``qvel`` as float arrays of the model's sizes, else a one-line error:
        a policy that sees NaN says so rather than command anything."""
        check_kind(t, "t", int | float | np.floating, "the simulation time in s (a number)")
        if not math.isfinite(t):
            raise ValueError(f"t must be a finite time in s, got {t}")
        qpos = _coordinates("qpos", qpos, self.geometry.nq, batched=True)
        qvel = _coordinates("qvel", qvel, self.geometry.nv, batched=True)
        if qpos.shape[:-1] != qvel.shape[:-1]:
            raise ValueError(
                f"qpos and qvel hold different numbers of states: {qpos.shape}, {qvel.shape}"
            )
        return qpos, qvel

    def __call__(self, t: float, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        qpos, qvel = self._checked(t, qpos, qvel)
        single = np.ndim(qpos) == 1
        if self._held is None or self.control_period is None or t >= self._next_time - 1e-9:
            geo = self.geometry
            force = np.nan_to_num(self.force(t, qpos, qvel), nan=0.0)
            ctrl = np.zeros((force.shape[0], geo.nu))
            value = force / geo.newton_per_ctrl
            if geo.ctrl_range is not None:
                value = np.clip(value, *geo.ctrl_range)
            ctrl[:, geo.actuator] = value
            self._held = ctrl
            if self.control_period is not None:
                start = max(self._next_time, t) if self._next_time > -math.inf else t
                self._next_time = start + self.control_period
        return self._held[0].copy() if single else self._held.copy()


def make_policy(
    model: mujoco.MjModel,
    controller: str = "swingup",
    *,
    slider: str = "slider",
    hinge: str = "hinge",
    actuator: str | None = None,
    control_period: float | None = None,
    gains: dict[str, float] | None = None,
    balance_law: str = "lqr",
    balance_design: str = "model",
    swingup_gains: SwingUpGains | None = None,
    anti_windup: bool = True,
    delay_periods: int = 0,
    swingup_mode: str = "plan",
    plan_horizon: float = 2.5,
    replan_every: int = 1,
    replan_iterations: int = 1,
) -> Policy:
    """A policy for any MuJoCo cart-pole with a slide and a hinge joint.

    ``controller`` is ``"swingup"`` (with ``balance_law`` after capture) or a balance law
    (``pid-smc``, ``pid-smc-eq``, ``smc``, ``pid``, ``lqr``). By default the swing-up
    tracks a plan made on the model read from ``model`` and balances with the LQR designed
    from it, so that it is near the model's fastest swing-up and quiet on any pole;
    ``swingup_mode="energy"`` and ``balance_law="pid-smc"`` give the scenarios' energy
    pump and the paper's law (with its lean loop, whose gains were chosen on our pole).
    A gain the chosen law does not read is refused. ``control_period`` (s) holds each
    command for that long and integrates the surface's integral with it; ``None``
    computes on every call and assumes one call per physics step. ``gains`` override the
    paper's (swing-up: ``k = 5``, see :data:`SWINGUP_BALANCE_GAINS`). ``anti_windup``
    holds the surface's integral while the actuator's force limit saturates the command
    (where the model has one; ``False``: the paper's law). ``delay_periods``: the loop's
    known delay in whole control periods (needs ``control_period``); the policy then
    predicts the state over it with its nominal model and the commands in flight
    (:class:`smcsim.control.prediction.DelayCompensated`, the scenarios' ``delay_comp=on``).
    With ``balance_law="lqr"`` after a swing-up, ``balance_design`` ``"model"`` weighs
    the LQR by Bryson's rule on the model read from ``model`` and its force limit
    (:func:`smcsim.control.lqr.model_weights`; ``gains`` may then not hold ``lqr_q_*`` or
    ``lqr_r``), ``"weights"`` by the ``lqr_q_*`` and ``lqr_r`` of ``gains``.
    ``swingup_mode`` ``"plan"`` swings up by tracking a plan made on the model read from
    ``model`` over ``plan_horizon`` s, ``"mpc"`` replans it every ``replan_every``
    periods by ``replan_iterations`` iLQR iterations
    (:class:`smcsim.control.swingup.SwingUpController`), ``"energy"`` by the energy pump.
    """
    for name, value in (("slider", slider), ("hinge", hinge), ("controller", controller)):
        check_kind(value, name, str, "a name (a string)")
    check_kind(balance_law, "balance_law", str, "a controller name (a string)")
    check_kind(balance_design, "balance_design", str, "model or weights")
    if actuator is not None:
        check_kind(actuator, "actuator", str, "an actuator's name (a string) or None")
    check_kind(anti_windup, "anti_windup", bool, "True or False")
    check_kind(swingup_mode, "swingup_mode", str, "energy, plan or mpc")
    if control_period is not None:
        check_kind(control_period, "control_period", int | float | np.floating, "seconds or None")
        check_range(control_period, "control_period", low=0.0, low_open=True)
    if gains is not None:
        check_mapping(gains, "gains", "gain names to values")
    if swingup_gains is not None and not isinstance(swingup_gains, SwingUpGains):
        raise TypeError(f"swingup_gains must be a SwingUpGains, got {type(swingup_gains).__name__}")
    geometry = read_cartpole(model, slider=slider, hinge=hinge, actuator=actuator)
    if not isinstance(delay_periods, int | np.integer) or not 0 <= delay_periods <= 1000:
        raise ValueError(
            f"delay_periods must be a whole number in [0, 1000], got {delay_periods!r}"
        )
    if delay_periods and control_period is None:
        raise ValueError("delay_periods needs a control_period (s): the delay is in periods")
    if control_period is not None:
        substeps(control_period, geometry.timestep)  # an integer multiple of the timestep
    period = control_period or geometry.timestep
    names = ("swingup", *CONTROLLERS)
    if controller not in names:
        raise ValueError(f"controller must be one of {', '.join(names)}, got {controller!r}")
    law = balance_law if controller == "swingup" else controller
    if law not in CONTROLLERS:
        raise ValueError(f"balance_law must be one of {', '.join(CONTROLLERS)}, got {law!r}")
    if balance_design not in BALANCE_DESIGNS:
        raise ValueError(
            f"balance_design must be one of {', '.join(BALANCE_DESIGNS)}, got {balance_design!r}"
        )
    base = SWINGUP_BALANCE_GAINS if controller == "swingup" else {**DEFAULT_GAINS, **LQR_GAINS}
    all_gains = {**base, **(gains or {})}
    check_gains(gains or {})  # an unknown key is named as such first
    unread = _unread_gains(law, gains or {}, all_gains)
    if unread:  # none accepted and then ignored
        raise ValueError(
            f"gains {', '.join(unread)}: not read by the {law} law; set balance_law (or "
            "controller) to the law that reads them, or leave them out"
        )
    nominal = CartPoleNominal(geometry.params)
    # the actuator's limits: they clip the commands in flight whatever the anti-windup
    limits = None
    if geometry.force_limit is not None:
        limits = (-float(geometry.force_limit), float(geometry.force_limit))
    limit = geometry.force_limit
    if limit is None:  # unlimited actuator: pump with at most 1.5 g of cart acceleration
        limit = (
            1.5 * geometry.params.gravity * (geometry.params.cart_mass + geometry.params.pole_mass)
        )
    if controller == "swingup" and law == "lqr" and balance_design == "model":
        given = [k for k in MODEL_LQR_KEYS if k in (gains or {})]
        if given:  # none accepted and then ignored
            raise ValueError(
                f"gains {', '.join(given)}: read only with balance_design='weights'; "
                "balance_design='model' weighs the LQR from the model"
            )
        all_gains.update(model_weights(geometry.params, float(limit)))
    balance = build_controller(
        law,
        model=nominal,
        gains=all_gains,
        control_period=period,
        input_sign=-1.0,
        windup_limits=limits if anti_windup else None,
    )
    if controller != "swingup":
        return Policy(
            geometry, _predicting(balance, nominal, delay_periods, limits), control_period
        )
    swing = SwingUpController(
        params=geometry.params,
        balance=balance,
        force_limit=float(limit),
        track_limit=geometry.track_limit,
        slider_damping=geometry.slider_damping,
        gains=swingup_gains or SwingUpGains(),
        swingup_mode=swingup_mode,
        physics_step=geometry.timestep,
        plan_horizon=plan_horizon,
        replan_every=replan_every,
        replan_iterations=replan_iterations,
    )
    bounds = (-float(limit), float(limit))
    return Policy(geometry, _predicting(swing, nominal, delay_periods, bounds), control_period)


def _unread_gains(law: str, gains: dict, all_gains: dict) -> list[str]:
    """The keys of ``gains`` that the cart-pole law ``law`` does not read."""
    if law == "lqr":
        read = {*CARTPOLE_LQR_KEYS, "lqr_r", "lqr_q_x_int"}
    else:
        read = set(needed_gains(law, all_gains))
        if law in SLIDING_CONTROLLERS:
            read |= set(CHOICE_KEYS)
    return [key for key in gains if key not in read]


def _predicting(controller, nominal: CartPoleNominal, periods: int, limits):
    """``controller`` predicting over ``periods`` of delay (itself for none)."""
    if not periods:
        return controller
    return DelayCompensated(controller, nominal, int(periods), controller.control_period, limits)


def run_policy(
    model: mujoco.MjModel,
    policy: Policy,
    *,
    duration: float,
    qpos0=None,
    qvel0=None,
    delay_steps: int = 0,
) -> dict[str, np.ndarray]:
    """Step ``model`` with ``policy`` for ``duration`` s (one call per physics step).

    ``delay_steps``: the actuator gets each ``ctrl`` that many physics steps after the
    policy computed it (zero before the first arrives), a loop with a transport delay.
    Returns ``time``, ``state`` (the controllers' ``(nt, 4)`` convention), ``ctrl`` (the
    actuator's units), ``force`` (N: the force the actuator puts on the slider, its
    scalar force times its gear, MuJoCo's ``qfrc_actuator``) and ``mode`` (swing-up
    policies) per physics step.
    """
    if not isinstance(model, mujoco.MjModel):
        raise TypeError(f"model must be a compiled mujoco.MjModel, got {type(model).__name__}")
    if not isinstance(policy, Policy):
        raise TypeError(f"policy must be a Policy (make_policy), got {type(policy).__name__}")
    check_kind(duration, "duration", int | float | np.floating, "a number of seconds")
    check_range(duration, "duration", low=0.0, low_open=True)
    if not isinstance(delay_steps, int | np.integer) or delay_steps < 0:
        raise ValueError(f"delay_steps must be a whole number >= 0, got {delay_steps!r}")
    data = mujoco.MjData(model)
    if qpos0 is not None:
        data.qpos[:] = _coordinates("qpos0", qpos0, model.nq, batched=False)
    if qvel0 is not None:
        data.qvel[:] = _coordinates("qvel0", qvel0, model.nv, batched=False)
    mujoco.mj_forward(model, data)
    policy.reset()
    steps = round(duration / model.opt.timestep)
    pipe = [np.zeros(model.nu) for _ in range(delay_steps)]
    geo = policy.geometry
    out = {
        "time": np.empty(steps),
        "state": np.empty((steps, 4)),
        "ctrl": np.empty((steps, model.nu)),
        "force": np.empty(steps),
        "mode": np.zeros(steps, dtype=np.int8),
    }
    for k in range(steps):
        out["time"][k] = data.time
        out["state"][k] = geo.to_state(data.qpos, data.qvel)[0]
        pipe.append(policy(data.time, data.qpos, data.qvel))
        data.ctrl[:] = pipe.pop(0)
        out["ctrl"][k] = data.ctrl
        if policy.mode is not None:
            out["mode"][k] = policy.mode[0]
        mujoco.mj_step(model, data)
        # the force on the slider, N: the actuator's force times its gear, as transmitted
        out["force"][k] = data.qfrc_actuator[geo.slider_dof]
    return out
