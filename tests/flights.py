"""The paper's spiral case as a ``FlightConfig``, to keep the tests' call sites short (imported as ``flights``:
pytest puts this folder on ``sys.path``)."""

from __future__ import annotations

from typing import Any, Callable

import pytest

from acnfc.cascade import CascadeOptions
from acnfc.critics import Critic
from sims.config.tree import ACNFCController, FlightConfig
from sims.effects.disturbance import WhiteNoiseRollMoment
from sims.flight.compiled import ENV_INTERPRETED
from sims.trajectory import Spiral


def spiral_config(critic: Critic = Critic.FUZZY, *, disturbed: bool = False, cascade: CascadeOptions | None = None,
                  **fields: Any) -> FlightConfig:
    """Eq. 20's spiral (R 10 m, w 0.5 rad/s, c 1 m/s) flown by the ACNFC with ``critic``'s critics (Table 3 PD or
    Tables 4-6 fuzzy) in ``cascade`` (default: the reproduction set), with Table 9's white-noise roll moment when
    ``disturbed``; ``fields`` replace any ``FlightConfig`` field (defaults: 40 s from rest, seed 0)."""
    controller = ACNFCController(critic, cascade if cascade is not None else CascadeOptions())
    config = FlightConfig(trajectory=Spiral(), controller=controller,
                          disturbance=WhiteNoiseRollMoment() if disturbed else None)
    return config.replace(**fields)


@pytest.fixture
def interpreted(monkeypatch: pytest.MonkeyPatch) -> Callable[[Callable[[], Any]], Any]:
    """Runs a callable with the interpreted loop forced (a test module imports this fixture to use it)."""
    def run(call: Callable[[], Any]) -> Any:
        with monkeypatch.context() as patch:
            patch.setenv(ENV_INTERPRETED, "1")
            return call()
    return run
