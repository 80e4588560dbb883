"""``smcsim benchmark``: every law tuned alike on one task, judged on the nominal plant and
a held-out mismatch draw (:mod:`smcsim.tuning.benchmark`)."""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from smcsim.cli.common import (
    add_backend_options,
    add_plant_option,
    add_weights_option,
    check_outputs,
    flat,
    note,
    parse_floats,
    print_table,
)
from smcsim.io import atomic_write_json

__all__ = ["add_benchmark_parser", "cmd_benchmark"]


def add_benchmark_parser(sub) -> None:
    from smcsim.tuning import METHODS
    from smcsim.tuning.benchmark import TASKS

    p = sub.add_parser(
        "benchmark",
        help="tune every law alike on a task and judge each on a held-out mismatch draw",
        description="Tune each law (pid, smc, pid-smc-eq, pid-smc, lqr, and PID-SMC with "
        "the super-twisting and the discrete reaching law) with the same optimiser, "
        "budget, seeds, cost (weights from the task alone) and search-range rule, on the "
        "nominal plant and over a mismatch envelope; judge each on the nominal plant and "
        "on a held-out draw; sweep the effort weight for Pareto fronts and each weight "
        "for the ranking's sensitivity. Defaults: the paper's budget (50 x 90), 5 seeds, "
        "8 robust-tuning plants, 200 held-out plants.",
    )
    p.add_argument(
        "task", choices=tuple(TASKS), help="the task (a scenario as the benchmark runs it)"
    )
    p.add_argument(
        "--laws",
        default=None,
        help="comma-separated laws (default: every one that applies, the sign versions "
        "smc/sign and pid-smc-eq/sign on request)",
    )
    p.add_argument("--optimizer", default="mpso", choices=METHODS)
    p.add_argument("--particles", type=int, default=50, help="population size (default 50)")
    p.add_argument("--iters", type=int, default=90, help="iterations (default 90)")
    p.add_argument("--seeds", type=int, default=5, help="tuning seeds 0 .. N-1 (default 5)")
    p.add_argument(
        "--robust-samples",
        type=int,
        default=8,
        metavar="M",
        help="plants of the robust tuning (default 8; 0: no robust tuning)",
    )
    p.add_argument(
        "--holdout", type=int, default=200, help="held-out plants per seed (default 200)"
    )
    p.add_argument(
        "--sweep",
        default="0,0.1,10,100",
        metavar="F,F,...",
        help="factors on the effort weight for the Pareto fronts (default 0,0.1,10,100; "
        "the factor 1 is the table's run)",
    )
    p.add_argument(
        "--sensitivity",
        default="0.1,10",
        metavar="F,F,...",
        help="factors applied to each weight in turn for the ranking's sensitivity "
        "(default 0.1,10; the effort's settings are shared with --sweep)",
    )
    add_weights_option(
        p,
        "the cost's weights in place of the task's (effort, chatter, tv, cart, ...)",
    )
    add_plant_option(
        p, " the cart-pole tasks tune on (default twin; judged on MuJoCo, and on the twin too)"
    )
    p.add_argument("--json", metavar="PATH", help="write the results as JSON (atomically)")
    p.add_argument("--png", metavar="PATH", help="write the Pareto fronts as PNG (matplotlib)")
    p.add_argument("--checkpoint", metavar="PATH", help="keep finished units here (resumable)")
    p.add_argument("--resume", action="store_true", help="start from --checkpoint's units")
    add_backend_options(p, "tuning runs' populations")
    p.set_defaults(func=cmd_benchmark)


def _items(text: str, option: str, what: str) -> list[str]:
    """A comma-separated option's items; ``ValueError`` naming ``option`` for an empty one."""
    items = [x.strip() for x in text.split(",")]
    if not all(items):
        raise ValueError(f"{option} expects comma-separated {what}, got {text!r}")
    return items


def _factors(text: str, option: str, what: str) -> tuple[float, ...]:
    items = _items(text, option, f"numbers (factors on {what})")
    try:
        return tuple(float(x) for x in items)
    except ValueError:
        raise ValueError(f"{option} expects comma-separated numbers, got {text!r}") from None


def cmd_benchmark(args: argparse.Namespace) -> int:
    from smcsim.tuning.benchmark import TASKS, Budget, plot_pareto, run_benchmark
    from smcsim.tuning.parallel import Backend

    check_outputs(args, "json", "png", "checkpoint")
    if args.resume and not args.checkpoint:
        raise ValueError("--resume needs --checkpoint PATH")
    if args.png:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            raise ValueError("--png needs matplotlib: pip install 'smcsim[plot]'") from None
    budget = Budget(
        args.optimizer,
        args.particles,
        args.iters,
        args.seeds,
        args.robust_samples,
        args.holdout,
        _factors(args.sweep, "--sweep", "the effort weight"),
        _factors(args.sensitivity, "--sensitivity", "each weight"),
    )
    weights = parse_floats(flat(args.weights), "--weights") if args.weights else None
    backend = Backend(
        args.workers, args.scheduler, args.dask_local, args.connect_timeout, args.threads
    )
    task = TASKS[args.task]
    laws = None if args.laws is None else _items(args.laws, "--laws", "law names")
    if args.resume and not Path(args.checkpoint).exists():
        note(f"--resume: {args.checkpoint} does not exist yet; starting the benchmark afresh")

    def on_start(meta: dict) -> None:  # every check has passed; the work starts
        print(f"benchmark {args.task}: {task.why}")
        print(
            f"  budget: {budget.optimizer} {budget.particles} x {budget.iters}, seeds "
            f"0-{budget.seeds - 1}, robust tuning over {budget.samples} plants, "
            f"{budget.holdout} held-out plants per seed; weights "
            + ", ".join(f"{k} {v:g}" for k, v in meta["weights"].items())
        )
        print(f"  envelope: {' '.join(task.vary)}", flush=True)

    def on_unit(number: int, total: int, unit: dict) -> None:
        cost = "failed" if unit["cost"] is None else f"{unit['cost']:.4g}"
        held = unit["holdout"]
        judged = "" if held is None else f", held-out {100 * held['success_rate']:.1f} %"
        scale = unit["scale"]
        scaled = "" if scale is None else f" {scale['weight']} x{scale['factor']:g}"
        print(
            f"  [{number}/{total}] {unit['law']} {unit['mode']} seed {unit['seed']}"
            f"{scaled}: cost {cost}{judged} ({unit['wall_s']:.1f} s)",
            file=sys.stderr,
            flush=True,
        )

    report = run_benchmark(
        args.task,
        laws=laws,
        budget=budget,
        weights=weights,
        backend=backend,
        checkpoint=args.checkpoint,
        resume=args.resume,
        on_unit=on_unit,
        on_start=on_start,
        plant=args.plant,
    )
    for name in ("summary", "sensitivity"):
        table = report["tables"][name]
        print_table([table["columns"], *table["rows"]])
    print(f"  wall time {report['wall_time_s']:.1f} s on {report['backend']}")
    if args.json:
        report["command"] = "smcsim " + shlex.join(args.argv)
        atomic_write_json(args.json, report)
        print(f"wrote {args.json}")
    if args.png:
        plot_pareto(args.png, args.task, report["pareto"], report["control_units"])
        print(f"wrote {args.png}")
    return 0
