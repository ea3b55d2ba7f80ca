"""The suite's scheduling: the test files holding a test marked ``long`` (real processes, servers, many flights:
seconds each) run first, shared out among the xdist workers; the rest follow in their collection order.

``--dist worksteal`` (pyproject's addopts) hands each of the n workers one contiguous n-th of the tests, and a
worker whose share is done takes from another's queue. The files with long tests are therefore dealt to the
front of the shares, the one with the fewest long tests so far taking the next file: every worker starts on
its part of them, and what is left to steal at the end is short tests, so the workers finish within seconds of
each other rather than one waiting on a 15 s test that came last. A file moves whole: its module-scoped fixtures
(a trained policy, a server, a flight) are set up once, as in collection order. (Were xdist to split otherwise,
only the balance would suffer: every test still runs once.)
"""

from __future__ import annotations

import sys
import time as _time

import pytest


def pytest_collection_modifyitems(config, items):
    if not hasattr(config, "workerinput"):
        # Not an xdist worker (-n 0, a mutation run's selection): the collection order, so that a file's fast
        # tests still run before its long ones (a mutant a fast test kills is not left to the long one).
        return
    workers = int(config.workerinput.get("workercount", 1))
    files: dict[str, list] = {}
    for item in items:
        files.setdefault(item.nodeid.split("::", 1)[0], []).append(item)
    weight = {name: sum(1 for item in tests if item.get_closest_marker("long")) for name, tests in files.items()}
    if not any(weight.values()):
        return
    fronts: list[list] = [[] for _ in range(workers)]
    load = [0] * workers
    for name in sorted((n for n in files if weight[n]), key=lambda n: -weight[n]):
        k = load.index(min(load))
        fronts[k] += files[name]
        load[k] += weight[name]
    rest = [item for name, tests in files.items() if not weight[name] for item in tests]
    size = len(items) // workers  # worksteal's first share per worker (the last takes the remainder)
    ordered = []
    for k in range(workers):
        take = (size - len(fronts[k])) if k < workers - 1 else len(rest)
        ordered += fronts[k] + rest[:max(take, 0)]
        rest = rest[max(take, 0):]
    items[:] = ordered + rest


#: Seconds a test may wait in the tuning study's ``next_slot`` in all (a test's own waits there are at most a few
#: heartbeats): past it the test fails instead of waiting on, so that a study that would never end (a mutation of
#: its loop, or a regression) fails in seconds rather than at the runner's timeout. Only ``next_slot``'s sleeps
#: count: ``run_workers`` polls its workers for as long as a real study takes, which a loaded machine stretches.
STUDY_WAIT_LIMIT_S = 20.0


class _BoundedTime:
    """``time`` for ``sims.experiments.tuning.study``, whose ``sleep`` fails once ``next_slot`` has asked it for
    more than ``STUDY_WAIT_LIMIT_S`` in all within the test."""

    def __init__(self) -> None:
        self.slept = 0.0

    def __getattr__(self, name):
        return getattr(_time, name)

    def sleep(self, seconds: float) -> None:
        if sys._getframe(1).f_code.co_name == "next_slot":
            self.slept += seconds
            if self.slept > STUDY_WAIT_LIMIT_S:
                raise AssertionError(f"the tuning study's next_slot waited more than {STUDY_WAIT_LIMIT_S:g} s in one "
                                     "test: it would not end")
        _time.sleep(seconds)


@pytest.fixture(autouse=True)
def _study_waits_end(monkeypatch):
    study = sys.modules.get("sims.experiments.tuning.study")
    if study is not None:
        monkeypatch.setattr(study, "time", _BoundedTime())
    yield
