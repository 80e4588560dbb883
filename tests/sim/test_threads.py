"""The thread budget and blocks of runs (smcsim.threads): a task's budget reaches the
controller's compiled work, blocks cover the runs once, every block is run and its
error raised, and the planner's plans do not depend on how many threads made them."""

from __future__ import annotations

import os
import threading

import numpy as np
import pytest

from smcsim import threads
from smcsim.control.planning import REST, SwingUpPlanner
from smcsim.plants.cartpole import CartPoleParams


def test_a_budget_holds_within_its_block_and_is_restored_after():
    assert threads.available() == (os.cpu_count() or 1)
    with threads.budget(3):
        assert threads.available() == 3
        with threads.budget(1):
            assert threads.available() == 1
        assert threads.available() == 3
        seen = []  # a new thread starts from the default, not from this context
        worker = threading.Thread(target=lambda: seen.append(threads.available()))
        worker.start()
        worker.join()
        assert seen == [os.cpu_count() or 1]
    assert threads.available() == (os.cpu_count() or 1)
    for bad in (-1, 1.5, True, "2"):
        with pytest.raises(ValueError, match="threads must be a whole number >= 0"):
            with threads.budget(bad):
                pass


@pytest.mark.parametrize(("n", "count"), [(0, 2), (1, 4), (5, 2), (7, 3), (64, 2)])
def test_blocks_cover_the_runs_once_in_nearly_equal_parts(n, count):
    spans = threads.blocks(n, count)
    assert len(spans) == min(n, count)
    covered = [i for a, b in spans for i in range(a, b)]
    assert covered == list(range(n))
    sizes = [b - a for a, b in spans]
    assert not sizes or max(sizes) - min(sizes) <= 1
    with threads.budget(2):
        assert len(threads.blocks(10)) == 2


def test_every_block_runs_and_the_first_error_is_raised_after_all_are_done():
    done = []

    def work(a, b):
        done.append((a, b))
        if a == 5:
            raise RuntimeError("block 5 failed")

    with pytest.raises(RuntimeError, match="block 5 failed"):
        threads.run_blocks(work, threads.blocks(10, 2))
    assert sorted(done) == [(0, 5), (5, 10)]
    threads.run_blocks(work, [])  # no runs: no call


def test_the_planners_plans_are_the_same_on_one_thread_or_two():
    planner = SwingUpPlanner(CartPoleParams(), 10.0, 0.01, 0.001, track_limit=1.5, horizon=2.0)
    rng = np.random.default_rng(5)
    starts = REST + rng.normal(0.0, [0.02, 0.02, 0.02, 0.05], (6, 4))
    starts[0] = [0.3, np.pi - 0.4, 0.2, -0.5]  # one from the grid, the others warm
    with threads.budget(1):
        one = planner.plan(starts)
        replan_one = planner.replan(one.states[:, 3], one.forces, iterations=2)
    with threads.budget(2):
        two = planner.plan(starts)
        replan_two = planner.replan(one.states[:, 3], one.forces, iterations=2)
    for a, b in ((one, two), (replan_one, replan_two)):
        np.testing.assert_array_equal(a.forces, b.forces)
        np.testing.assert_array_equal(a.gains, b.gains)
        np.testing.assert_array_equal(a.cost, b.cost)


def test_a_study_tasks_threads_are_its_planners_budget(monkeypatch):
    """run_task's ``threads`` is what the swing-up planner may use while the task runs."""
    from smcsim.study import Study
    from smcsim.study.core import run_task

    seen = []
    plan = SwingUpPlanner.plan

    def spy(self, state, *args, **kwargs):
        seen.append(threads.available())
        return plan(self, state, *args, **kwargs)

    monkeypatch.setattr(SwingUpPlanner, "plan", spy)
    study = Study(
        "cartpole-swingup",
        {"plant": "twin", "swingup_mode": "plan", "duration": 2.0},
        ("swingup",),
        ("true_pole_mass=*0.9:1.1",),
        2,
        0,
    )
    task = study.tasks(study.design().size)[0]
    rows = run_task(study, task, threads=1)
    assert len(rows) == 2 and seen and set(seen) == {1}
    assert threads.available() == (os.cpu_count() or 1)
