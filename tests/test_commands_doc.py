"""docs/commands.md is each listed command's --help as its parser prints it now (sims.cli.reference).

One test per command, so that a module's mutation run selects only its own command's (tools/mutation.py): a
changed help text, option, metavar or required flag fails it. argparse's layout differs a little between
Python versions: the page is compared on the version that rendered it (its header says which).
"""

from __future__ import annotations

import re
import sys

import pytest

from sims.cli import reference

_TEXT = reference.PAGE.read_text(encoding="utf-8")
_RENDERED_WITH = re.search(re.escape(reference.PYTHON_MARK) + r"(\d+)\.(\d+)", _TEXT)
same_python = pytest.mark.skipif(
    _RENDERED_WITH is None or tuple(map(int, _RENDERED_WITH.groups())) != sys.version_info[:2],
    reason="docs/commands.md was rendered with another Python (argparse's layout differs): python -m "
           "sims.cli.reference --write renders it with this one")


def _section(command: str) -> str:
    match = re.search(rf"^## `{re.escape(command)}`\n\n```text\n(.*?)\n```\n", _TEXT, re.M | re.S)
    assert match, f"docs/commands.md has no section for {command}"
    return match.group(1)


@same_python
@pytest.mark.parametrize("command", list(reference.COMMANDS))
def test_the_page_holds_each_commands_help_as_its_parser_prints_it(command):
    assert _section(command) == reference.help_text(reference.COMMANDS[command]).rstrip("\n")


@same_python
def test_the_page_is_what_the_generator_writes():
    assert _TEXT == reference.render()  # the header, the order, nothing else on it


def test_the_help_is_wrapped_at_the_pages_width_whatever_the_terminal(monkeypatch):
    monkeypatch.setenv("COLUMNS", "60")
    text = reference.help_text("sims.experiments.tuning.report")
    assert max(map(len, text.splitlines())) > 60
    assert max(map(len, text.splitlines())) <= reference.WIDTH
    assert reference.help_text("sims.experiments.tuning.report", width=60) != text
    assert __import__("os").environ["COLUMNS"] == "60"  # given back
