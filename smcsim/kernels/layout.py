"""The kinds of plant and nominal model, and the named columns of every table a kernel
reads: the parameter rows of each kind (``q`` of a nominal model, ``p`` of a plant), the
law table's columns, and the signal rows of the closed loop's buffer (named after
:data:`smcsim.result.SIGNALS`). The Python classes fill the tables by these names; a
kernel reads them by the index constants here.
"""

from __future__ import annotations

from smcsim.result import SIGNALS

# kinds of nominal model (affine) and plant (advance)
NO_MODEL, CARTPOLE, TANK, VDP = 0, 1, 2, 3
RUNAWAY = 1e6  # a state or control beyond this magnitude counts as diverged
LPH_TO_CM3_PER_S = 1.0 / 3.6

# the columns of each kind's parameter rows, named as the plant classes name the fields
# (SI units for the cart-pole, cm and L/h for the tank); a kernel reads them by index
MODEL_COLUMNS = {
    CARTPOLE: ("cart_mass", "pole_mass", "pole_inertia", "pole_com", "gravity", "hinge_damping"),
    TANK: ("radius_cm", "height_cm", "discharge", "level_floor_cm"),
    VDP: ("stiffness", "damping", "input_gain"),
}
PLANT_COLUMNS = {
    # the twin of the MJCF cart-pole: the model's columns, then the slider's damping, the
    # motor's gain, the disturbance channel (CHANNEL_CODES), the hinge-to-tip length, and
    # the channel's generalised forces per unit of d over the current period (slider N,
    # hinge N m; set from the state at each period's start, as MuJoCo's plant takes them)
    CARTPOLE: (
        *MODEL_COLUMNS[CARTPOLE],
        "slider_damping",
        "motor_gain",
        "channel",
        "tip_length",
        "slider_per_d",
        "hinge_per_d",
        "slider_friction",
        "hinge_friction",
        "force_limit",
    ),
    # leak_step: the physics step from which the leak is open
    TANK: ("radius_cm", "height_cm", "discharge", "leak_k", "leak_step", "level_floor_cm"),
    VDP: MODEL_COLUMNS[VDP],
}
CP_CART, CP_POLE, CP_INERTIA, CP_COM, CP_GRAVITY, CP_DAMPING = range(6)
CPP_SLIDER_DAMPING, CPP_GAIN, CPP_CHANNEL, CPP_TIP, CPP_SLIDER_D, CPP_HINGE_D = range(6, 12)
CPP_SLIDER_FRICTION, CPP_HINGE_FRICTION, CPP_FORCE_LIMIT = range(12, 15)


# the disturbance channels of smcsim.plants.cartpole.CHANNELS, by code
CHANNEL_CODES = {"pole": 0.0, "cart": 1.0, "tip": 2.0}
TM_RADIUS, TM_HEIGHT, TM_DISCHARGE, TM_FLOOR = range(4)
TP_RADIUS, TP_HEIGHT, TP_DISCHARGE, TP_LEAK, TP_LEAK_STEP, TP_FLOOR = range(6)
VDP_STIFFNESS, VDP_DAMPING, VDP_GAIN = range(3)
assert MODEL_COLUMNS[CARTPOLE].index("hinge_damping") == CP_DAMPING
assert PLANT_COLUMNS[CARTPOLE][:6] == MODEL_COLUMNS[CARTPOLE]
assert PLANT_COLUMNS[CARTPOLE].index("hinge_per_d") == CPP_HINGE_D
assert PLANT_COLUMNS[CARTPOLE].index("force_limit") == CPP_FORCE_LIMIT
assert MODEL_COLUMNS[TANK].index("level_floor_cm") == TM_FLOOR
assert PLANT_COLUMNS[TANK].index("level_floor_cm") == TP_FLOOR
assert PLANT_COLUMNS[TANK].index("leak_step") == TP_LEAK_STEP
assert MODEL_COLUMNS[VDP].index("input_gain") == VDP_GAIN

# one row of the law table: the general reaching law -k s - ksc |s|^alpha sw(s) + v, with
# sw = sat(s / phi) if use_sat else sign(s) and the super-twisting state v' = -k2 sign(s)
# (k2 = 0: v stays 0); hold adds to kd in the rate split (the discrete law's Kp T / 2);
# is_pid selects the plain PID on (kp, ki, kd), is_fl the feedback-linearising law
# u = (y_r^(r) - f + ki z + kp e + kd e') / g (the LQR)
LAW_COLUMNS = (
    "kp",
    "ki",
    "kd",
    "k",
    "ksc",
    "alpha",
    "phi",
    "use_sat",
    "is_pid",
    "is_fl",
    "aw_lo",
    "aw_hi",
    "k2",
    "hold",
    # the cart-pole's full-state LQR (lqr on the cart-pole, control.lqr.CartPoleLQR): its
    # gain on (x, theta, x', theta'), its integral's gain in ki (on the cart's integral)
    "is_state_lqr",
    "lqr_k0",
    "lqr_k1",
    "lqr_k2",
    "lqr_k3",
)
(KP, KI, KD, K, KSC, ALPHA, PHI, USE_SAT, IS_PID, IS_FL, AW_LO, AW_HI, K2, HOLD) = (
    LAW_COLUMNS.index(c) for c in LAW_COLUMNS[: LAW_COLUMNS.index("is_state_lqr")]
)
IS_STATE_LQR = LAW_COLUMNS.index("is_state_lqr")
LQR_K = LAW_COLUMNS.index("lqr_k0")  # the gain's first column; the others follow it

(
    OUTPUT,
    REFERENCE,
    ERROR,
    SLIDING,
    CONTROL,
    CONTROL_EQ,
    CONTROL_SW,
    APPLIED,
    DISTURBANCE,
    ERROR_RATE,
) = (
    SIGNALS.index(name)
    for name in (
        "output",
        "reference",
        "error",
        "sliding",
        "control",
        "control_eq",
        "control_sw",
        "applied",
        "disturbance",
        "error_rate",
    )
)
assert len(SIGNALS) == 10, "every signal of SIGNALS is recorded by _run_chunk"
