"""``Monitor``: what watches a flight as it flies (a live recording), for both twins of the loop."""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from sims.flight.result import FlightResult

__all__ = ["Monitor"]


class Monitor(Protocol):
    """Watches a flight as it flies (a live recording): ``log`` gets the periods flown since the last call."""

    every: int  # periods between calls

    def log(self, chunk: FlightResult) -> None:
        """``chunk``: a ``FlightResult`` of the periods since the previous call (``time`` absolute)."""
