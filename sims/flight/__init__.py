"""The one closed loop: ``loop.fly`` (interpreted) and its compiled twin ``compiled``, the result object
(``result.FlightResult``), its metrics (Eq. 19) and ``run.run_flight``, which flies a ``FlightConfig``."""
