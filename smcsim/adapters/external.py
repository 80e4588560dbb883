"""A user's policy run by the engine like one of the library's laws: a trained agent or a
hand-written law judged on the same draws, metrics and success criterion.

A policy is named ``module:factory``: ``factory(config)`` (``config`` the
:class:`~smcsim.scenarios.ScenarioConfig` of the runs, as an environment of
:mod:`smcsim.adapters.gym` would hold it) returns a callable from a batch of
observations ``(n, size)`` to actions ``(n, 1)`` or ``(n,)`` in ``[-1, 1]``, the spaces of
:class:`smcsim.adapters.interface.Interface`. The factory is called once per engine call
(one batch of runs, from time 0), so a policy with memory starts afresh with it.
"""

from __future__ import annotations

import dataclasses
import importlib
import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from smcsim import scenarios as sc
from smcsim.adapters.episodes import PLANT_ONLY
from smcsim.adapters.interface import Interface
from smcsim.control.controllers import ControlOutput

__all__ = ["POLICY", "PolicyController", "check_policy", "load_factory", "policy_setup"]

POLICY = "policy:"  # a study's controller name for a user policy: policy:module:factory


def load_factory(name: str) -> Callable[[sc.ScenarioConfig], Callable]:
    """The factory ``module:factory`` names; ``ValueError`` naming what is wrong."""
    if not isinstance(name, str):
        raise ValueError(f"--policy must be module:factory, got {name!r}")
    module, sep, attr = name.partition(":")
    if not sep or not module or not attr:
        raise ValueError(f"--policy {name}: expected module:factory (e.g. my.agent:make)")
    try:
        mod = importlib.import_module(module)
    except ImportError as err:
        raise ValueError(f"--policy {name}: cannot import {module!r} ({err})") from None
    except Exception as err:  # the user's module raised while importing
        raise ValueError(f"--policy {name}: importing {module!r} raised {_said(err)}") from None
    factory = getattr(mod, attr, None)
    if not callable(factory):
        raise ValueError(f"--policy {name}: {module!r} has no callable {attr!r}")
    return factory


def _said(err: BaseException) -> str:
    text = str(err).splitlines()[0] if str(err) else ""
    return f"{type(err).__name__}: {text}" if text else type(err).__name__


def build_policy(name: str, config: sc.ScenarioConfig) -> Callable:
    """``factory(config)`` of policy ``name``, a callable; ``ValueError`` if it raises."""
    factory = load_factory(name)
    try:
        policy = factory(config)
    except Exception as err:
        raise ValueError(f"--policy {name}: the factory raised {_said(err)}") from None
    if not callable(policy):
        raise ValueError(
            f"--policy {name}: the factory returned {type(policy).__name__}, not a callable "
            "from observations to actions"
        )
    return policy


class PolicyController:
    """A policy as the engine's :class:`~smcsim.sim.engine.Controller`: each period the
    measured state (``plant_state``) and the reference become the observation, the
    action the command. It runs in the engine's Python loop."""

    needs_plant_state = True
    mode_names = ("policy",)
    boundary_layer = math.nan

    def __init__(self, name: str, policy: Callable, interface: Interface, control_period: float):
        self.name, self.policy, self.interface = name, policy, interface
        self.control_period = control_period

    def init(self, n: int) -> None:
        return None

    def step(self, state, t, y, y_dot, ref, plant_state=None) -> tuple[ControlOutput, Any]:
        n = plant_state.shape[0]
        obs = self.interface.observe(
            np.full(n, t), plant_state, y, np.broadcast_to(np.asarray(ref, float), (n, 3))
        )
        try:
            action = self.policy(obs)
        except Exception as err:
            raise ValueError(f"--policy {self.name}: the policy raised {_said(err)}") from None
        try:
            u = self.interface.command(action, n)
        except ValueError as err:
            raise ValueError(f"--policy {self.name}: {err}") from None
        zeros = np.zeros(n)
        return ControlOutput(u, u, zeros, np.full(n, np.nan)), state


def policy_setup(
    config: sc.ScenarioConfig, name: str, *, n: int = 1, batch: Mapping | None = None
) -> sc.Setup:
    """The spec of ``n`` runs of ``config`` (as :func:`smcsim.scenarios.build`) with policy
    ``name`` (``module:factory``) as their controller."""
    spec = sc.build(config, PLANT_ONLY, n=n, batch=batch).spec
    try:
        interface = Interface.of(config, spec)
    except ValueError as err:
        raise ValueError(f"--policy {name}: {err}") from None
    policy = build_policy(name, config)
    meta = {**spec.meta, "controller": POLICY + name}
    spec = dataclasses.replace(spec, meta=meta)
    return sc.Setup(spec, PolicyController(name, policy, interface, spec.control_period))


def check_policy(config: sc.ScenarioConfig, name: str) -> None:
    """Refuse, before any run, a policy that cannot be loaded or built, or whose action on
    the scenario's first observation has the wrong shape or is not finite."""
    setup = policy_setup(config, name)
    spec, ctrl = setup.spec, setup.controller
    x0 = spec.x0
    y = spec.plant.output(x0)
    vi = spec.plant.velocity_index
    rate = x0[:, vi] if vi is not None else np.zeros(1)
    ctrl.step(None, 0.0, y, rate, spec.reference.sample(0.0), plant_state=x0)
