"""``sims.fly --list trajectories|controllers|cells``: what a flight can fly, read from the registries.

Nothing here is a list of its own: the trajectories are ``sims.trajectory.TRAJECTORIES``, the controllers the
configuration tree's choice (``sims.config.tree.CONTROLLER_CHOICE``: the ACNFC and every ``Baseline``), the cells
``sims.experiments.cells.REGISTRY``, each cell printed as the flags that fly it.
"""

from __future__ import annotations

import inspect
from typing import Any, Sequence

from sims.config.options import OptionInfo

__all__ = ["LISTS", "listing"]

#: What ``--list`` takes.
LISTS = ("trajectories", "controllers", "cells")


def _first_line(obj: Any) -> str:
    doc = inspect.getdoc(obj) or ""
    return doc.split("\n\n")[0].replace("\n", " ").strip()


def _flag_value(value: Any) -> str:
    if isinstance(value, (tuple, list)):
        return ",".join(_flag_value(v) for v in value)
    if isinstance(value, float):
        return repr(value)  # the shortest text that reads back as the same float: the flags fly the cell exactly
    return str(getattr(value, "value", value))


def _trajectories() -> list[str]:
    from sims.trajectory import TRAJECTORIES

    width = max(map(len, TRAJECTORIES))
    lines = ["trajectories (--trajectory NAME; or a user's package.module:attribute, docs/trajectories.md):"]
    lines += [f"  {name:<{width}}  {_first_line(cls)}" for name, cls in TRAJECTORIES.items()]
    return lines


def _controllers() -> list[str]:
    from sims.config.tree import CONTROLLER_CHOICE, VARIANTS, ACNFCController
    from acnfc.critics import Critic

    names = list(CONTROLLER_CHOICE.kinds)
    width = max(map(len, names))
    lines = ["controllers (--controller NAME; or a user's package.module:attribute; docs/acnfc.md, "
             "docs/baselines.md):"]
    for name in names:
        if name == "acnfc":
            text = (f"{_first_line(ACNFCController)} (--critic {'|'.join(c.value for c in Critic)}, "
                    f"--variant {'|'.join(VARIANTS)})")
        else:  # the law's own one-line description, from the class the registry builds
            from acnfc.baselines import make_baseline

            try:
                text = _first_line(type(make_baseline(name)))
            except (ModuleNotFoundError, OSError, ValueError) as error:  # an optional solver or policy missing
                text = f"(cannot be built here: {error})"
        lines.append(f"  {name:<{width}}  {text}")
    return lines


def _cells(options: Sequence[OptionInfo]) -> list[str]:
    from sims.experiments.cells import REGISTRY, cell

    flags = {info.key: (info.flags[0] if info.flags else info.flag) for info in options}
    width = max(map(len, REGISTRY))
    lines = ["cells (named effect settings of the experiments, docs/cells.md), each as the flags that fly it:"]
    for name, entry in REGISTRY.items():
        settings = cell(name).settings
        text = " ".join(f"{flags.get(key, '--' + key.replace('_', '-'))} {_flag_value(value)}"
                        for key, value in settings.items()) or "(nothing: the base flight)"
        lines.append(f"  {name:<{width}}  {text}")
        lines.append(f"  {'':<{width}}    {entry.description}")
    return lines


def listing(what: str, options: Sequence[OptionInfo]) -> str:
    """The text of ``--list what``; ``options``: the command's flags (a cell's keys are shown as them)."""
    if what == "trajectories":
        lines = _trajectories()
    elif what == "controllers":
        lines = _controllers()
    elif what == "cells":
        lines = _cells(options)
    else:
        raise ValueError(f"--list takes one of {', '.join(LISTS)}, got {what!r}")
    return "\n".join(lines)
