"""The cart-pole family: the MuJoCo plant with the paper's Table 1 parameters.

The "true" plant is the MJCF model stepped in MuJoCo with per-run ``true_*`` masses,
inertia and centre of mass; the controller keeps the nominal model of ``cart_mass``,
``pole_mass``, ``pole_inertia`` and ``pole_com``. ``theta`` is measured from upright.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

import numpy as np

from smcsim.control.controllers import (
    CARTPOLE_LQR_KEYS,
    CONTROLLERS,
    DEFAULT_GAINS,
    PAPER_GAINS,
    build_controller,
)
from smcsim.control.lqr import BALANCE_DESIGNS, MODEL_LQR_KEYS, model_weights
from smcsim.control.swingup import (
    GAIN_RANGES,
    PLAIN_SWINGUP,
    PLANNER_SETTINGS,
    SWINGUP_K,
    SWINGUP_MODES,
    SwingUpController,
    SwingUpGains,
)
from smcsim.plants.cartpole import CHANNELS, TRACK_MARGIN_M, CartPoleNominal, CartPoleParams
from smcsim.plants.mujoco_fields import INTEGRATOR_NAMES, JOINT_MOTOR_FIELDS, JointMotor
from smcsim.scenarios.core import (
    Batch,
    Family,
    Scenario,
    Values,
    View,
    disturbance_of,
    per_run,
    register,
    true_value,
    windup_limits,
)
from smcsim.scenarios.params import (
    GAIN_MAX,
    Param,
    gain,
    lqr_weights,
    noise,
    state,
    true_param,
)
from smcsim.sim.references import Constant
from smcsim.sim.spec import SimSpec

__all__ = ["CARTPOLE", "PLAIN_SWINGUP_SETTINGS", "params"]


# the true plant a cart-pole scenario runs on (smcsim.plants.twin for the second)
PLANTS = ("mujoco", "twin")


def _plain_settings() -> dict[str, Any]:
    """:data:`smcsim.control.swingup.PLAIN_SWINGUP` as scenario settings."""
    plain = dict(PLAIN_SWINGUP)
    out: dict[str, Any] = {f"swing_{k}": plain.pop(k) for k in list(plain) if k in GAIN_RANGES}
    out["swing_capture_angle"] = plain.pop("capture_angle")
    out["swing_observer"] = "on" if plain.pop("energy_observer") else "off"
    out["swing_capture"] = "lqr" if plain.pop("capture_lqr") else "law"
    assert not plain, plain
    return out


# the earlier swing-up (model energy, the balance law capturing alone) as `--set` values
PLAIN_SWINGUP_SETTINGS = MappingProxyType(_plain_settings())
TRUE_KEYS = ("true_cart_mass", "true_pole_mass", "true_pole_inertia", "true_pole_com")
MASS_FIELDS = ("cart_mass", "pole_mass", "pole_inertia", "pole_com")  # of CartPoleParams
# sensor noise per measured state, in the plant's state order
NOISE_KEYS = {
    "x": "cart position (m)",
    "theta": "pole angle (rad)",
    "x_dot": "cart velocity (m/s)",
    "theta_dot": "pole rate (rad/s)",
}
JOINT_KEYS = {f"true_{name}": name for name in JOINT_MOTOR_FIELDS}


# the planner's settings as the swing-up controller defaults them
PLANNER_DEFAULTS = MappingProxyType(
    {name: SwingUpController.__dataclass_fields__[name].default for name in PLANNER_SETTINGS}
)


def params() -> dict[str, Param]:
    return {
        "theta0": state(0.2, "initial pole angle from upright (rad)", 100.0),
        "theta_dot0": state(0.0, "initial pole rate (rad/s)", 1000.0),
        "x0": state(0.0, "initial cart position (m; inside the track)", 100.0),
        "x_dot0": state(0.0, "initial cart velocity (m/s)", 100.0),
        "force_limit": Param(
            math.inf,
            "actuator force limit (N; inf = none, as in the paper)",
            low=0.0,
            low_open=True,
            allow_inf=True,
        ),
        "track_limit": Param(
            math.inf,
            "half track length, a hard slider limit (m; inf = none)",
            low=0.0,
            low_open=True,
            allow_inf=True,
        ),
        "dist_channel": Param(
            "pole",
            "where d enters: pole (theta'' in rad/s^2), cart or tip (N)",
            choices=CHANNELS,
            kind=str,
        ),
        "integrator": Param("Euler", "MuJoCo integrator", choices=INTEGRATOR_NAMES, kind=str),
        "plant": Param(
            "mujoco",
            "the true plant: mujoco (the MJCF stepped in MuJoCo) or twin (its analytic twin, "
            "compiled: the same Euler steps, no Coulomb friction)",
            choices=PLANTS,
            kind=str,
        ),
        "pid_kp": gain(
            DEFAULT_GAINS["pid_kp"], "PID baseline Kp (N/rad; ours, the paper gives none)", low=0.0
        ),
        "pid_ki": gain(DEFAULT_GAINS["pid_ki"], "PID baseline Ki (N/(rad s); ours)", low=0.0),
        "pid_kd": gain(DEFAULT_GAINS["pid_kd"], "PID baseline Kd (N s/rad; ours)", low=0.0),
        # the swing-up's capture LQR weights: one design of the cart-pole's LQR
        **lqr_weights(
            dict(
                zip(
                    CARTPOLE_LQR_KEYS,
                    zip(
                        SwingUpGains().lqr_weights,
                        ("x (1/m^2)", "theta (1/rad^2)", "x' (s^2/m^2)", "theta' (s^2/rad^2)"),
                        strict=True,
                    ),
                    strict=True,
                )
            ),
            SwingUpGains().lqr_effort,
            "1/N^2",
        ),
        "lqr_q_x_int": gain(
            0.0,
            "lqr: weight on the cart's integral int x dt (1/(m^2 s^2); 0: no integral; ours)",
            low=0.0,
        ),
        **{
            f"swing_{name}": gain(
                getattr(SwingUpGains(), name),
                spec.doc,
                low=spec.low,
                low_open=spec.low_open,
                high=GAIN_MAX if spec.high is None else spec.high,
            )
            for name, spec in GAIN_RANGES.items()
        },
        "swing_capture_angle": Param(
            SwingUpGains().capture_angle,
            "swing-up: capture once |theta| is below (rad)",
            low=0.0,
            low_open=True,
            high=0.85,
        ),
        "swing_observer": Param(
            "on" if SwingUpGains().energy_observer else "off",
            "swing-up pumps on the apex-reset energy observer (on) or the model's energy (off)",
            choices=("on", "off"),
            kind=str,
        ),
        "swing_capture": Param(
            "lqr" if SwingUpGains().capture_lqr else "law",
            "swing-up capture: a full-state LQR on the nominal model (lqr) or the balance law",
            choices=("law", "lqr"),
            kind=str,
        ),
        "swingup_mode": Param(
            "energy",
            "how the swing-up controller swings the pole up: the energy pump (energy) or "
            "tracking a plan made on its model from the state it starts from (plan), or "
            "replanning it from the measured state as it goes (mpc)",
            choices=SWINGUP_MODES,
            kind=str,
        ),
        "plan_horizon": Param(
            PLANNER_DEFAULTS["plan_horizon"],
            "swingup_mode plan and mpc: the plan's horizon (s)",
            low=0.1,
            high=10.0,
        ),
        "replan_every": Param(
            PLANNER_DEFAULTS["replan_every"],
            "swingup_mode mpc: periods between replans",
            kind=int,
            low=1,
            high=1000,
        ),
        "replan_iterations": Param(
            PLANNER_DEFAULTS["replan_iterations"],
            "swingup_mode mpc: iLQR iterations a replan",
            kind=int,
            low=1,
            high=1000,
        ),
        "plan_departure": Param(
            PLANNER_DEFAULTS["plan_departure"],
            "swingup_mode plan and mpc: a run whose angle leaves its plan by more than this, "
            "or released from a capture, pumps energy until capture (rad; inf: never, and a "
            "released run plans afresh)",
            low=0.0,
            low_open=True,
            allow_inf=True,
        ),
        "balance_law": Param(
            "pid-smc",
            "balance law of the swing-up controller after capture",
            choices=tuple(CONTROLLERS),
            kind=str,
        ),
        "balance_design": Param(
            "model",
            "balance_law lqr after a swing-up: weights by Bryson's rule on the controller's "
            "model, the bands BALANCE_BANDS and the force limit (model; ours), or the lqr_q_* "
            "and lqr_r given (weights)",
            choices=BALANCE_DESIGNS,
            kind=str,
        ),
        "cart_mass": Param(1.0, "controller's model: cart mass (kg)", low=0.0, low_open=True),
        "pole_mass": Param(0.1, "controller's model: pole mass (kg)", low=0.0, low_open=True),
        "pole_inertia": Param(
            0.006, "controller's model: pole inertia about its centre of mass (kg m^2)", low=0.0
        ),
        "pole_com": Param(
            0.3, "controller's model: hinge to pole centre of mass (m)", low=0.0, low_open=True
        ),
        "true_cart_mass": true_param("cart mass (kg)", "cart_mass", low=0.0, low_open=True),
        "true_pole_mass": true_param("pole mass (kg)", "pole_mass", low=0.0, low_open=True),
        "true_pole_inertia": true_param(
            "pole inertia about its centre of mass (kg m^2)",
            "pole_inertia",
            low=0.0,
            low_open=True,
        ),
        "true_pole_com": true_param(
            "hinge to centre-of-mass distance (m)", "pole_com", low=0.0, low_open=True
        ),
        "true_slider_damping": true_param("slider viscous damping (N s/m)", 0.0, low=0.0),
        "true_hinge_damping": true_param("hinge viscous damping (N m s/rad)", 0.0, low=0.0),
        "true_slider_friction": true_param("slider Coulomb friction (N)", 0.0, low=0.0),
        "true_hinge_friction": true_param("hinge Coulomb friction (N m)", 0.0, low=0.0),
        "true_motor_gain": true_param(
            "motor gain, a factor on the commanded force", 1.0, low=0.0, low_open=True
        ),
        "true_force_limit": true_param(
            "motor force limit (N; the controller clips at force_limit)",
            "force_limit",
            low=0.0,
            low_open=True,
        ),
        "true_track_limit": true_param(
            "half track length (m; the controller plans with track_limit)",
            "track_limit",
            low=0.0,
            low_open=True,
        ),
        **{f"noise_{key}": noise(doc) for key, doc in NOISE_KEYS.items()},
    }


def check(v: Values) -> None:
    if v["physics_step"] > 0.05:
        raise ValueError("physics_step must be <= 0.05 s for the cart-pole")
    if abs(v["x0"]) >= v["track_limit"] - TRACK_MARGIN_M:
        raise ValueError(
            f"x0 must lie inside the track, |x0| < track_limit - {TRACK_MARGIN_M * 1e3:g} mm = "
            f"{v['track_limit'] - TRACK_MARGIN_M:g} m, got {v['x0']}"
        )


def check_values(v: Values, batch: Batch) -> None:
    """Masses, inertia and centre of mass MuJoCo's compiler accepts, at each extreme."""
    from smcsim.plants import mjcf  # loads MuJoCo

    fields = dict(zip(TRUE_KEYS, MASS_FIELDS, strict=True))
    base = {f: v[f] for f in fields.values()}
    for key, name in fields.items():
        if key not in batch:
            continue
        arr = np.asarray(batch[key], dtype=np.float64)
        arr = arr[~np.isnan(arr)]
        for value in {float(arr.min()), float(arr.max())} if arr.size else ():
            try:
                mjcf.build_spec(params=CartPoleParams(**{**base, name: value})).compile()
            except ValueError as err:
                raise ValueError(
                    f"MuJoCo rejects {key}={value:g}: {str(err).splitlines()[0]}"
                ) from None


def _limit(value: float) -> float | None:
    return None if math.isinf(value) else float(value)


@functools.cache
def _table() -> Mapping[str, Param]:
    """The family's parameter table, made once (each build reads it)."""
    return MappingProxyType(params())


def _joints(v: Values, batch: Batch, n: int) -> JointMotor | None:
    """The true joints and motor where given (``nan`` rows: the model's own value)."""
    schema = _table()
    given = {
        name: true_value(v, batch, key, schema[key].model_value(v), n)
        for key, name in JOINT_KEYS.items()
        if key in batch or not math.isnan(v[key])
    }
    return JointMotor(**given) if given else None


def _model_limit(nominal: float, joints: JointMotor | None, name: str) -> float | None:
    """The compiled model's limit: the nominal, or the largest true one where only the
    true plant has a limit (each run then gets its own)."""
    true = None if joints is None else getattr(joints, name)
    if math.isinf(nominal) and true is not None:
        return float(np.max(true)) if np.all(np.isfinite(true)) else None
    return _limit(nominal)


def build_spec(v: Values, batch: Batch, n: int, controller: str) -> SimSpec:
    """The MuJoCo cart-pole of ``v`` for ``n`` runs (``true_*`` per run where given)."""
    from smcsim.plants import mjcf, mujoco_cartpole  # MuJoCo loads with the first cart-pole

    nominal = CartPoleParams(v["cart_mass"], v["pole_mass"], v["pole_inertia"], v["pole_com"])
    force_limit, track_limit = _limit(v["force_limit"]), _limit(v["track_limit"])
    joints = _joints(v, batch, n)
    model = mjcf.build_model(
        track_limit=_model_limit(v["track_limit"], joints, "track_limit"),
        force_limit=_model_limit(v["force_limit"], joints, "force_limit"),
        physics_step=v["physics_step"],
        integrator=v["integrator"],
    )
    # a true_* left unset is the controller model's value, which need not be the MJCF's
    own = mjcf.read_cartpole(model).params
    mismatch = (
        any(not math.isnan(v[k]) for k in TRUE_KEYS)
        or any(k in batch for k in TRUE_KEYS)
        or any(getattr(nominal, f) != getattr(own, f) for f in MASS_FIELDS)
    )
    truth = None
    if mismatch:
        truth = CartPoleParams(
            true_value(v, batch, "true_cart_mass", nominal.cart_mass, n),
            true_value(v, batch, "true_pole_mass", nominal.pole_mass, n),
            true_value(v, batch, "true_pole_inertia", nominal.pole_inertia, n),
            true_value(v, batch, "true_pole_com", nominal.pole_com, n),
        )
    plant = mujoco_cartpole.MujocoCartPole(
        model,
        params=truth,
        joints=joints,
        channel=v["dist_channel"],
        wrap_output=controller == "swingup",
    )
    if v["plant"] == "twin":
        from smcsim.plants.twin import CartPoleTwin

        plant = CartPoleTwin.from_model(
            model,
            params=truth,
            joints=joints,
            channel=plant.channel,
            wrap_output=plant.wrap_output,
        )
    x0 = np.stack([per_run(v, batch, k, n) for k in ("x0", "theta0", "x_dot0", "theta_dot0")], 1)
    true_track = None if joints is None else joints.track_limit
    return SimSpec(
        plant=plant,
        nominal=CartPoleNominal(nominal),
        x0=x0,
        duration=v["duration"],
        control_period=v["control_period"],
        physics_step=v["physics_step"],
        reference=Constant(0.0),
        disturbance=disturbance_of(v, batch, n),
        control_limits=None if force_limit is None else (-force_limit, force_limit),
        track_limit=track_limit,
        output_units="rad",
        control_units="N",
        input_sign=-1.0,  # near upright g < 0: pushing the cart forward tips the pole back
        meta=MappingProxyType({"nominal": nominal}),
        true_track_limit=true_track,
        track_margin=TRACK_MARGIN_M,
    )


@functools.cache
def _lqr_defaults() -> dict[str, float]:
    """The family's defaults of the weights that balance_design=model derives."""
    schema = params()
    return {key: schema[key].default for key in MODEL_LQR_KEYS}


def build_swingup(
    v: Values, batch: Batch, n: int, spec: SimSpec, gains: dict[str, Any]
) -> SwingUpController:
    """The swing-up with ``balance_law`` after capture, on the nominal model; the
    ``swing_*`` gains may be per run."""
    if spec.control_limits is None:
        raise ValueError("force_limit must be finite for the swing-up controller")
    if v["balance_law"] == "lqr" and v["balance_design"] == "model":
        defaults = _lqr_defaults()
        given = [k for k in MODEL_LQR_KEYS if k in batch or v[k] != defaults[k]]
        if given:  # none accepted and then ignored
            raise ValueError(
                f"{', '.join(given)}: read only with balance_design=weights; the swing-up's "
                "balance LQR has its weights from the model with balance_design=model"
            )
        gains = {**gains, **model_weights(spec.meta["nominal"], spec.control_limits[1])}
    balance = build_controller(
        v["balance_law"],
        model=spec.nominal,
        gains=gains,
        control_period=spec.control_period,
        input_sign=spec.input_sign,
        windup_limits=windup_limits(v, spec),
    )
    return SwingUpController(
        params=spec.meta["nominal"],
        balance=balance,
        force_limit=spec.control_limits[1],
        track_limit=spec.track_limit,
        gains=SwingUpGains(
            **{
                name: per_run(v, batch, f"swing_{name}", n)
                if f"swing_{name}" in batch
                else v[f"swing_{name}"]
                for name in GAIN_RANGES
            },
            capture_angle=v["swing_capture_angle"],
            energy_observer=v["swing_observer"] == "on",
            capture_lqr=v["swing_capture"] == "lqr",
        ),
        swingup_mode=v["swingup_mode"],
        physics_step=spec.physics_step,
        plan_horizon=v["plan_horizon"],
        replan_every=v["replan_every"],
        replan_iterations=v["replan_iterations"],
        plan_departure=v["plan_departure"],
    )


# the paper's Table 2: rise and 2 % settling time of theta (s)
TABLE_2 = MappingProxyType(
    {
        "smc": {"rise_time_s": 0.35, "settling_time_s": 0.55},
        "pid-smc-eq": {"rise_time_s": 0.1, "settling_time_s": 0.125},
        "pid-smc": {"rise_time_s": 0.02, "settling_time_s": 0.02},
    }
)


def held_out(config) -> list[dict]:
    """Held-out tuning cases. Swing-up: a start with a rate, a start off centre, a 10 %
    heavier pole, a 10 % lighter cart; balance: another start, a 20 % heavier pole with
    another start, a 20 % lighter cart, half the disturbance (or one where there is none)."""
    if config.scenario.swingup_criteria:
        return [
            {"theta_dot0": 0.5},
            {"x0": 0.3},
            {"true_pole_mass": config["pole_mass"] * 1.1},
            {"true_cart_mass": config["cart_mass"] * 0.9},
        ]
    return [
        {"theta0": -0.3},
        {"theta0": 0.1, "true_pole_mass": config["pole_mass"] * 1.2},
        {"true_cart_mass": config["cart_mass"] * 0.8},
        {"dist_amp": 0.5 * config["dist_amp"] if config["dist_amp"] else 5.0},
    ]


CARTPOLE = Family(
    "cartpole",
    params,
    build_spec,
    check,
    MappingProxyType({"swingup": build_swingup}),
    check_values,
    noise_keys=tuple(f"noise_{key}" for key in NOISE_KEYS),
    held_out=held_out,
    view=View("mujoco", "cart-pole (3-D)"),
)

register(
    Scenario(
        "cartpole-balance",
        CARTPOLE,
        "Pole from 0.2 rad and 10 s (ours), d = 10 sin t in the pole channel, paper gains, "
        "no force or track limit (the cart drifts freely, as in the paper). The paper's "
        "text starts hanging, which its law manages only with no limits (up to 4e4 N, the "
        "cart travelling about 1.9 km: g = 0 at +-pi/2); Table 2 is reproduced from near "
        "upright. Success (ours): the run stays on the track and |theta| <= 0.05 rad over "
        "the last 2 s.",
        {"dist": "sine", "dist_amp": 10.0, "dist_omega": 1.0},
        (10.0, 0.01, 0.001),
        paper_table=TABLE_2,
    )
)
register(
    Scenario(
        "cartpole-balance-surface",
        CARTPOLE,
        "Table 2 started on the sliding surface: cartpole-balance with theta' (0) = "
        "-(Kp / Kd) 0.2 = -26.25 rad/s, so s(0) = 0 and no reaching phase; what is left is "
        "the surface's own decay (time constant Kd / Kp = 7.6 ms) under d = 10 sin t.",
        {
            "dist": "sine",
            "dist_amp": 10.0,
            "dist_omega": 1.0,
            "theta_dot0": -PAPER_GAINS["kp"] / PAPER_GAINS["kd"] * 0.2,
        },
        (10.0, 0.01, 0.001),
        paper_table=TABLE_2,
    )
)
# the rig balance's disturbance: a force on the cart, matched with the motor's, so the
# ideal controller F = -d holds the pole upright and the cart at rest with |F| <= RIG_DIST_N
RIG_DIST_N = 2.0
# the rig's LQR by Bryson's rule (ours): each weight 1 / (what the task accepts)^2, the
# success bands for x (0.1 m) and theta (0.05 rad), 0.5 m/s and 1 rad/s for the rates,
# 0.1 m s for the cart's integral (which holds the cart against static friction), the
# 10 N limit for F
RIG_LQR = {
    "lqr_q_x": 100.0,
    "lqr_q_theta": 400.0,
    "lqr_q_x_dot": 4.0,
    "lqr_q_theta_dot": 1.0,
    "lqr_q_x_int": 100.0,
    "lqr_r": 0.01,
}
register(
    Scenario(
        "cartpole-balance-rig",
        CARTPOLE,
        "Ours, the balance a real rig could run: the swing-up's 10 N motor and +-1.5 m "
        f"track, pole from 0.2 rad, d = {RIG_DIST_N:g} sin t N on the cart, 10 s. The "
        "disturbance is matched: F = -d holds the pole upright and the cart at rest, within "
        f"{RIG_DIST_N:g} of the 10 N. The balance law runs inside the swing-up controller "
        "(capture by the law itself, the lean loop that centres the cart, braking before "
        "the track's ends), the same for every law; PID-SMC with the swing-up's k = 5, "
        "the LQR (which centres the cart itself) weighted by Bryson's rule on the success "
        "bands, with an integral on the cart. "
        "Success as for the swing-up: the "
        "force within the limit, the slider limit never hit, |theta| < 0.05 rad and "
        "|x| < 0.1 m over the last 2 s.",
        {
            "theta0": 0.2,
            "force_limit": 10.0,
            "track_limit": 1.5,
            "dist": "sine",
            "dist_amp": RIG_DIST_N,
            "dist_omega": 1.0,
            "dist_channel": "cart",
            "swing_capture": "law",
            "k": SWINGUP_K,
            "transient": 5.0,
            "balance_design": "weights",
            **RIG_LQR,
        },
        (10.0, 0.01, 0.001),
        default_controller="swingup",
        swingup_criteria=True,
    )
)
register(
    Scenario(
        "cartpole-impulse",
        CARTPOLE,
        "Pole upright at rest, the paper's 1000 delta(10 t) = impulse of area 100 rad/s in the "
        "pole channel at t = 0, as in the paper, applied literally (one physics step); "
        "dist=pulse with dist_width gives the finite version. Paper gains, no limits, 5 s "
        "(ours).",
        {"theta0": 0.0, "dist": "impulse", "dist_amp": 100.0, "dist_time": 0.0},
        (5.0, 0.01, 0.001),
    )
)
register(
    Scenario(
        "cartpole-swingup",
        CARTPOLE,
        "Ours (the paper has no swing-up): pole hanging at rest (theta = pi), force limit "
        "10 N, track +-1.5 m as a hard slider limit, no disturbance, 10 s; swing-up "
        "controller with the PID-SMC (paper surface, k = 5) after capture. Success: force "
        "within the limit, slider limit never hit, |theta| < 0.05 rad and |x| < 0.1 m over "
        "the last 2 s.",
        {
            "theta0": math.pi,
            "force_limit": 10.0,
            "track_limit": 1.5,
            "k": SWINGUP_K,
            "transient": 8.0,
        },
        (10.0, 0.01, 0.001),
        default_controller="swingup",
        swingup_criteria=True,
    )
)
