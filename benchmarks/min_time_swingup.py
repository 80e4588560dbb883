"""The minimum-time swing-up of the nominal cart-pole under the scenario's limits: the
physical limit our swing-up is measured against.

Same model (the shipped MJCF, 1 ms Euler), same actuator (force held over 10 ms control
periods, |F| <= 10 N) and track (|x| <= 1.5 m, less the 1 mm margin), from hanging at
rest. The time is the one our ``swingup_time_s`` measures: the first time ``T`` after
which ``|theta| < 0.1 rad`` for good. For a given ``T`` a force sequence over ``T + 1 s``
is sought by bounded nonlinear least squares (``scipy.optimize.least_squares``) that keeps
``|theta| <= 0.1 rad`` from ``T`` on, ends at rest upright (``theta = 0, theta' = 0,
x' = 0``, x free on the track) and never leaves the track; the Jacobian is taken by
finite differences of whole MuJoCo rollouts, one ``mujoco.rollout.rollout`` call of
``N + 1`` sequences. ``T`` is bisected to the shortest that succeeds. The optimiser is
local, so the result is an upper bound on the true minimum; it starts from two first
guesses, the force histories of our default swing-up and of the plain swing-up with fast
tuned gains, and keeps the better.

``--json PATH`` writes the figures for ``benchmarks/render_results.py``
(``docs/results/min_time_swingup.json``): the time found from each first guess, the best,
the longest time tried below it that was not found, and our swing-up's and the plain
swing-up's times from rest.

Usage: ``python benchmarks/min_time_swingup.py [--json PATH]`` (a few minutes on 2 cores).
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np
from mujoco import rollout
from scipy.optimize import least_squares

from smcsim import scenarios as sc
from smcsim.io import atomic_write_json
from smcsim.plants.cartpole import TRACK_MARGIN_M, wrap_angle
from smcsim.plants.mjcf import build_model
from smcsim.scenarios.cartpole import PLAIN_SWINGUP_SETTINGS

FORCE, TRACK, PERIOD = 10.0, 1.5, 0.01


BAND, HOLD = 0.1, 1.0  # rad, s

# a second first guess: the plain swing-up with the fast gains an earlier tuning run found
# (they swing up fast on the nominal model but fail held-out cases)
FAST = {
    **PLAIN_SWINGUP_SETTINGS,
    "swing_energy_gain": 220.67,
    "swing_cart_kx": 24.274,
    "swing_cart_kv": 0.1,
    "k": 9.045,
}


class Problem:
    def __init__(self, periods: int, entry: int) -> None:
        self.model = build_model(track_limit=TRACK, force_limit=FORCE)
        self.nsub = round(PERIOD / self.model.opt.timestep)
        self.n = periods
        self.entry = entry * self.nsub  # first physics step that must be in the band
        data = mujoco.MjData(self.model)
        data.qpos[1] = np.pi
        mujoco.mj_forward(self.model, data)
        size = mujoco.mj_stateSize(self.model, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        self.state0 = np.empty(size)
        mujoco.mj_getState(self.model, data, self.state0, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        self.datas = [mujoco.MjData(self.model) for _ in range(2)]

    def simulate(self, controls: np.ndarray) -> np.ndarray:
        """States ``(batch, N * nsub, nstate)`` of force sequences ``(batch, N)``."""
        ctrl = np.repeat(controls, self.nsub, axis=1)[:, :, None]
        state0 = np.broadcast_to(self.state0, (controls.shape[0], self.state0.size))
        states, _ = rollout.rollout(self.model, self.datas, state0, ctrl)
        return states

    def residuals(self, states: np.ndarray) -> np.ndarray:
        """Per sequence: terminal theta, theta', x', the track and the band violations."""
        x, theta = states[:, :, 1], wrap_angle(states[:, :, 2])  # time, qpos (x, theta), qvel
        x_dot, theta_dot = states[:, -1, 3], states[:, -1, 4]
        room = TRACK - TRACK_MARGIN_M - 0.01
        over = np.clip(np.abs(x) - room, 0.0, None)
        out = np.clip(np.abs(theta[:, self.entry :]) - (BAND - 0.002), 0.0, None)
        return np.stack(
            [
                theta[:, -1],
                0.2 * theta_dot,
                0.2 * x_dot,
                10.0 * np.sqrt((over**2).sum(axis=1)),
                10.0 * np.sqrt((out**2).sum(axis=1)),
            ],
            axis=1,
        )

    def fun(self, u: np.ndarray) -> np.ndarray:
        return self.residuals(self.simulate(u[None, :]))[0]

    def jac(self, u: np.ndarray) -> np.ndarray:
        h = 1e-4
        batch = np.vstack([u, u + h * np.eye(self.n)])
        r = self.residuals(self.simulate(batch))
        return ((r[1:] - r[0]) / h).T


def solve(entry: int, guess: np.ndarray, guess_entry: int) -> tuple[np.ndarray, np.ndarray]:
    """The best force sequence entering the band at period ``entry`` (from ``guess``,
    whose entry was ``guess_entry``: its swing-up part is stretched to fit)."""
    hold = round(HOLD / PERIOD)
    p = Problem(entry + hold, entry)
    swing = np.interp(np.linspace(0, 1, entry), np.linspace(0, 1, guess_entry), guess[:guess_entry])
    u0 = np.clip(np.concatenate([swing, guess[guess_entry : guess_entry + hold]]), -FORCE, FORCE)
    sol = least_squares(
        p.fun,
        u0,
        jac=p.jac,
        bounds=(-FORCE, FORCE),
        method="trf",
        max_nfev=40,
        xtol=1e-10,
        ftol=1e-10,
    )
    return sol.x, p.fun(sol.x)


def reached(r: np.ndarray) -> bool:
    return abs(r[0]) < 0.01 and abs(r[1] / 0.2) < 0.05 and r[3] < 1e-6 and r[4] < 1e-6


def _bisect(guess: np.ndarray, entry: int, low: int) -> tuple[float, float]:
    """The shortest swing-up time (s) the optimiser finds from ``guess`` (up at ``entry``),
    and the longest time tried below it that it did not find (s)."""
    lo, hi, best = low, entry, entry * PERIOD
    while hi - lo > 3:
        mid = (lo + hi) // 2
        u, r = solve(mid, guess, entry)
        ok = reached(r)
        print(
            f"  T = {mid * PERIOD:.2f} s: end theta {r[0]:+.4f} rad, theta' {r[1] / 0.2:+.4f} "
            f"rad/s, x' {r[2] / 0.2:+.4f} m/s, track {r[3]:.1e}, band {r[4]:.1e} -> "
            f"{'found' if ok else 'not found'}",
            flush=True,
        )
        if ok:
            hi, best, guess, entry = mid, mid * PERIOD, u, mid
        else:
            lo = mid
    return best, lo * PERIOD


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--low", type=float, default=1.0, help="shortest time tried (s)")
    ap.add_argument("--json", metavar="PATH", help="write the figures for the docs")
    args = ap.parse_args()
    config = sc.load("cartpole-swingup")
    guesses = {
        "our swing-up": config,
        "the plain swing-up with fast tuned gains": config.with_overrides(FAST),
    }
    start = time.perf_counter()
    best, ours, missed, found = np.inf, None, None, {}
    for label, guess_config in guesses.items():
        run = sc.run(guess_config)
        metrics = sc.scenario_metrics(guess_config, run)
        if ours is None:  # the first guess is our swing-up
            ours = metrics
        if not metrics["success"]:
            raise SystemExit(f"{label} does not swing up; nothing to improve on")
        entry = round(metrics["swingup_time_s"] / PERIOD)
        print(f"first guess: {label}, {entry * PERIOD:.2f} s")
        found[label], below = _bisect(run.applied[0], entry, round(args.low / PERIOD))
        if found[label] < best:
            best, missed = found[label], below
    print(
        f"fastest swing-up found on the nominal model (|F| <= {FORCE:g} N, |x| <= {TRACK:g} m, "
        f"{PERIOD * 1e3:g} ms hold, |theta| < {BAND:g} rad from then on): {best:.2f} s, "
        f"to within {3 * PERIOD:.2f} s ({time.perf_counter() - start:.0f} s of optimisation)"
    )
    print(
        f"our swing-up (smcsim run cartpole-swingup): swingup_time_s {ours['swingup_time_s']:.2f} s"
    )
    if args.json:
        plain_config = config.with_overrides(dict(PLAIN_SWINGUP_SETTINGS))
        plain = sc.scenario_metrics(plain_config, sc.run(plain_config))["swingup_time_s"]
        values = {
            "best_s": f"{best:.2f} s",
            "not_found_s": f"{missed:.2f} s",
            "from_ours_s": f"{found['our swing-up']:.2f} s",
            "from_fast_s": f"{found['the plain swing-up with fast tuned gains']:.2f} s",
            "ours_s": f"{ours['swingup_time_s']:.2f} s",
            "plain_s": f"{plain:.2f} s",
            "ours_above_pct": f"{100 * (ours['swingup_time_s'] / best - 1):.0f} %",
        }
        command = "python benchmarks/min_time_swingup.py --json docs/results/min_time_swingup.json"
        atomic_write_json(args.json, {"command": command, "tables": {}, "values": values})
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
