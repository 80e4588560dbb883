"""What the command modules share: option parsing, ``--gains`` files, output checks,
notes and tables. Imports nothing of the commands themselves."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from typing import Any

from smcsim.io import check_output_path
from smcsim.network import CONNECT_TIMEOUT_S

__all__ = [
    "add_backend_options",
    "add_plant_option",
    "add_set_option",
    "add_vary_options",
    "add_weights_option",
    "check_outputs",
    "flat",
    "note",
    "parse_floats",
    "parse_pairs",
    "parse_sets",
    "plant_override",
    "print_table",
    "read_gains",
]


def parse_pairs(items: Sequence[str], option: str) -> dict[str, str]:
    """``key=value`` items as a dict; ``ValueError`` naming ``option`` for a bad one."""
    out: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"{option} expects key=value, got {item!r}")
        out[key.strip()] = value.strip()
    return out


def parse_floats(items: Sequence[str], option: str) -> dict[str, float]:
    """``NAME=NUMBER`` items as a mapping (``ValueError`` naming the option for a bad one)."""
    out = {}
    for name, text in parse_pairs(items, option).items():
        try:
            out[name] = float(text)
        except ValueError:
            raise ValueError(f"{option} {name}= expects a number, got {text!r}") from None
    return out


def flat(groups) -> list[str]:
    """Repeated ``nargs="+"`` options (lists of lists, or plain strings) as one list."""
    return [item for group in groups for item in ([group] if isinstance(group, str) else group)]


def parse_sets(groups: Sequence[Sequence[str]] | Sequence[str]) -> dict[str, str]:
    """``--set a=1 b=2 --set c=3`` (each group a list of pairs) as a dict."""
    return parse_pairs(flat(groups), "--set")


def read_gains(path: str | None, scenario: str, controllers: Sequence[str]) -> dict[str, Any]:
    """The ``best_gains`` of a ``smcsim tune --json`` file (``{}`` without one).

    The file must come from tuning ``scenario`` and one of ``controllers`` (a
    ``swingup+LAW`` counts as ``swingup``): gains of another scenario or controller are
    refused (``ValueError`` naming both), not applied where they mean something else.
    """
    if not path:
        return {}
    try:
        with open(path) as fh:
            data = json.load(fh)
    except (OSError, ValueError) as err:
        raise ValueError(f"--gains {path}: cannot read a JSON file ({err})") from None
    gains = data.get("best_gains") if isinstance(data, dict) else None
    if not isinstance(gains, dict):
        raise ValueError(f"--gains {path}: no best_gains (write one with smcsim tune --json)")
    tuned_on, tuned_for = data.get("scenario"), data.get("controller")
    if tuned_on != scenario:
        raise ValueError(
            f"--gains {path}: tuned on scenario {tuned_on}, not {scenario}; give its values "
            "with --set to use them here"
        )
    names = sorted({c.partition("+")[0] for c in controllers})
    if tuned_for not in names:
        raise ValueError(
            f"--gains {path}: gains of controller {tuned_for}, not {' or '.join(names)}"
        )
    return gains


def check_outputs(args: argparse.Namespace, *options: str) -> None:
    """Every output path among ``options`` (attribute names: ``json``, ``rrd``, ...),
    before any work starts."""
    for name in options:
        value = getattr(args, name, None)
        if value:
            check_output_path(value, "--" + name.replace("_", "-"))


def note(text: str) -> None:
    """What a user should know, on stderr (not an error)."""
    print(f"note: {text}", file=sys.stderr)


def print_table(rows: Sequence[Sequence[str]], indent: str = "  ") -> None:
    """Rows of text cells (the first the header), each column as wide as its widest."""
    widths = [max(len(str(r[i])) for r in rows) for i in range(len(rows[0]))]
    for r in rows:
        print(indent + "  ".join(str(c).ljust(w) for c, w in zip(r, widths, strict=True)))


def add_set_option(p: argparse.ArgumentParser, what: str = "") -> None:
    """``--set KEY=VALUE ...`` (repeatable), the scenario overrides every command takes."""
    p.add_argument(
        "--set",
        nargs="+",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help=f"override scenario parameters{what} (--set a=1 b=2; repeatable); see "
        "'smcsim list --params SCENARIO'",
    )


def add_plant_option(p: argparse.ArgumentParser, what: str) -> None:
    """``--plant mujoco|twin``: the cart-pole's true plant (MuJoCo, or its analytic twin)."""
    p.add_argument(
        "--plant",
        choices=("mujoco", "twin"),
        default=None,
        help=f"the cart-pole's true plant{what}: mujoco or twin, the MJCF's compiled "
        "analytic twin (see docs/scenarios.md)",
    )


def plant_override(plant: str | None, scenario: str, sets: dict[str, str]) -> dict[str, str]:
    """``--plant`` as the scenario override ``plant`` (none if not given); ``ValueError``
    for a scenario that is not a cart-pole, or a ``--set plant=`` that says otherwise."""
    if plant is None:
        return {}
    from smcsim import scenarios as sc

    config = sc.load(scenario)
    if "plant" not in config.values:
        raise ValueError(f"--plant applies to the cart-pole scenarios; {scenario} is analytic")
    if sets.get("plant", plant) != plant:
        raise ValueError(f"--plant {plant} and --set plant={sets['plant']} disagree")
    return {"plant": plant}


def add_vary_options(p: argparse.ArgumentParser, samples_help: str) -> None:
    """``--vary NAME=SPEC`` (repeatable) and ``--samples M``, as ``smcsim robust`` reads them."""
    p.add_argument(
        "--vary",
        nargs="+",
        action="append",
        default=[],
        metavar="NAME=SPEC",
        help="a varied parameter (repeatable): name=lo:hi (uniform), name=lo:hi:n (grid), "
        "name=a,b,c (list), name=*lo:hi (relative to the nominal value)",
    )
    p.add_argument("--samples", type=int, default=None, help=samples_help)


def add_weights_option(p: argparse.ArgumentParser, helptext: str) -> None:
    """``--weights TERM=W ...``: the cost's weighted terms."""
    p.add_argument(
        "--weights", nargs="+", action="append", default=[], metavar="TERM=W", help=helptext
    )


def add_backend_options(p: argparse.ArgumentParser, what: str) -> None:
    """Where the work runs: ``--workers``, ``--scheduler``, ``--dask-local``,
    ``--connect-timeout`` and ``--threads``."""
    p.add_argument(
        "--workers",
        type=int,
        default=1,
        help=f"local worker processes that share the {what} (default 1: this process)",
    )
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="an existing Dask scheduler")
    p.add_argument(
        "--dask-local",
        type=int,
        metavar="N",
        help="start a Dask LocalCluster of N workers on 127.0.0.1",
    )
    p.add_argument(
        "--connect-timeout",
        type=float,
        default=CONNECT_TIMEOUT_S,
        metavar="S",
        help=f"seconds to wait for --scheduler to answer (default {CONNECT_TIMEOUT_S:g})",
    )
    p.add_argument(
        "--threads",
        type=int,
        default=None,
        help="engine threads per worker (default: the CPUs shared out)",
    )
