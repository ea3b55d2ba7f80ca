"""The rows of the tuning report: the controllers flown on the validation flights, by row name, and the stored
rows themselves (``validation.parquet`` in the report's ``--images`` folder).

One row is one (controller, validation flight): ``controller``, ``flight`` (its label), ``trajectory``, ``cell``,
``seed`` and the ``FlightScore`` fields. The flying (``sims.experiments.tuning.report``) writes them, the report's
facts (``report_facts``) read them, both by the names below.
"""

from __future__ import annotations

import json
from pathlib import Path

from acnfc.baselines import BASELINES
from acnfc.critics import Critic
from sims.experiments.tuning.study import read_rows, score_columns, write_rows

__all__ = ["ABLATIONS", "CONTROLLERS", "POOLED", "ROWS_TABLE", "SWAPS", "read_stored", "repeat_name", "write_stored"]

CONTROLLERS = ("ACNFC fuzzy, tuned", "ACNFC fuzzy, paper (hand)", "ACNFC PD, tuned", "ACNFC PD, paper (hand)",
               *BASELINES)  # one name per law, as the committed rows flew them
#: Where a tuned file also sets the flight preset's dead-zone and leakage: each half of it alone, to show which
#: of the two the gain comes from (the tuned tables with the preset's values; the paper's tables with the tuned).
ABLATIONS = ("ACNFC fuzzy, tuned tables only", "ACNFC fuzzy, tuned dead-zone/leakage only",
             "ACNFC PD, tuned gains only", "ACNFC PD, tuned dead-zone/leakage only",
             "ACNFC PD at the tuned fuzzy point", "ACNFC fuzzy at the tuned PD point")
#: The last two exist where both studies searched the same rows (``--space gains`` against the PD space): each
#: tuned point built as the other critic, which separates the critic's own effect from what the search found.
SWAPS = ABLATIONS[-2:]
#: The row names of the pooled selection (``--pool``): each critic's best candidate on the training flights.
POOLED = {Critic.FUZZY: "ACNFC fuzzy, pooled", Critic.PD: "ACNFC PD, pooled"}


def repeat_name(critic: Critic, folder: Path) -> str:
    """The row name of a repeated study's tuned critic (``--repeat-fuzzy``, ``--repeat-pd``)."""
    return f"ACNFC {'fuzzy' if critic is Critic.FUZZY else 'PD'}, tuned ({folder.name})"


#: The stored validation rows of a report, in its ``--images`` folder.
ROWS_TABLE = "validation.parquet"
_ROW_COLUMNS = [("controller", "string"), ("flight", "string"), ("trajectory", "string"), ("cell", "string"),
                ("seed", "int64"), *score_columns()]


def read_stored(images: Path) -> dict | None:
    """The stored rows of a report and what was stored with them (``preset``, ``preset_fields``, ``wall_s``,
    ``pool``) as one dict, from ``ROWS_TABLE`` or a former ``validation.json`` in ``images``; None if neither."""
    if (images / ROWS_TABLE).is_file():
        rows, meta = read_rows(images / ROWS_TABLE)
        return {**(meta or {}), "rows": rows}
    if (images / "validation.json").is_file():
        return json.loads((images / "validation.json").read_text(encoding="utf-8"))
    return None


def write_stored(images: Path, data: dict) -> Path:
    """Store ``data["rows"]`` as ``ROWS_TABLE`` in ``images``, the rest of ``data`` as its metadata.

    A ``validation.json`` there (the former form of the same rows) is superseded and removed.
    """
    path = write_rows(images / ROWS_TABLE, data["rows"], _ROW_COLUMNS, {k: v for k, v in data.items() if k != "rows"})
    (images / "validation.json").unlink(missing_ok=True)
    return path
