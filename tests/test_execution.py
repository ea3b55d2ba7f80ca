"""The engine's pool for work that is not a campaign's: any picklable spec and result, in order, lost workers."""

import os
import signal

import pytest

from sims.experiments.execution import WorkerLost, execute, execute_in_order


def _square(n):
    return n * n, os.getpid()


def _dies_on_3(n):
    if n == 3:
        os.kill(os.getpid(), signal.SIGKILL)  # as the kernel's OOM killer or a crash in C would
    return n * n


def test_results_come_back_in_the_order_of_the_specs_from_several_workers():
    specs = [5, 1, 4, 2, 3, 0]
    pooled = execute_in_order(specs, _square, jobs=2)
    assert [value for value, _ in pooled] == [n * n for n in specs]
    assert len({pid for _, pid in pooled} - {os.getpid()}) >= 1  # flown in worker processes
    serial = execute_in_order(specs, _square, jobs=1)
    assert [value for value, _ in serial] == [n * n for n in specs] and {pid for _, pid in serial} == {os.getpid()}


def test_progress_is_reported_once_per_result():
    seen = []
    execute_in_order(range(4), _square, jobs=2, on_progress=lambda done, total: seen.append((done, total)))
    assert seen == [(1, 4), (2, 4), (3, 4), (4, 4)]


def test_a_spec_that_kills_its_worker_twice_is_lost_and_the_others_are_kept():
    got = []
    execute(list(range(6)), got.append, jobs=2, fly=_dies_on_3, lost=lambda spec, message: (spec, message))
    lost = [r for r in got if isinstance(r, tuple)]
    assert sorted(r for r in got if not isinstance(r, tuple)) == [0, 1, 4, 16, 25]
    assert len(lost) == 1 and lost[0][0] == 3 and "worker process died" in lost[0][1]


def test_by_default_an_ordered_caller_gives_up_on_a_lost_spec():
    with pytest.raises(WorkerLost, match="worker process died.*: 3"):
        execute_in_order(range(6), _dies_on_3, jobs=2)
    assert execute_in_order(range(6), _dies_on_3, jobs=2, lost=lambda spec, message: -1) == [0, 1, 4, -1, 16, 25]
