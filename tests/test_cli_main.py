"""The one command: ``acnfc --help`` lists every subcommand, each subcommand's ``--help`` works, and the
``python -m sims.X`` entry points (the user's ``python -m sims.spiral``) are the same commands."""

import importlib
import shutil
import subprocess
import sys

import pytest

from sims.cli import main as cli
from sims.cli.main import SUBCOMMANDS


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(list(args), capture_output=True, text=True, timeout=120)


def test_acnfc_help_lists_every_subcommand_with_its_line():
    script = shutil.which("acnfc")
    assert script is not None, "the console script acnfc is not installed (pip install -e .)"
    done = _run(script, "--help")
    assert done.returncode == 0, done.stderr
    for name, sub in SUBCOMMANDS.items():
        assert any(line.split()[:1] == [name] and sub.help in line for line in done.stdout.splitlines()), name


def test_acnfc_version_and_bad_subcommands():
    done = _run(sys.executable, "-m", "sims.cli.main", "--version")
    assert done.returncode == 0 and done.stdout.startswith("acnfc ")
    done = _run(sys.executable, "-m", "sims.cli.main", "fyl")
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.strip().splitlines() == [
        f"acnfc: error: unknown subcommand 'fyl' (choose from {', '.join(SUBCOMMANDS)})"]
    done = _run(sys.executable, "-m", "sims.cli.main")  # no subcommand: the help, on an error status
    assert done.returncode == 2 and "subcommands:" in done.stdout


@pytest.mark.parametrize("name", list(SUBCOMMANDS))
def test_every_subcommand_help_works(name, capsys):
    module = importlib.import_module(SUBCOMMANDS[name].module)
    with pytest.raises(SystemExit) as exit_:
        module.main(["--help"])
    assert exit_.value.code in (0, None)
    out = capsys.readouterr().out
    assert out.startswith("usage:") and "--help" in out, out[:200]


@pytest.mark.parametrize("name", list(SUBCOMMANDS))
def test_every_subcommand_has_its_python_m_entry_point(name):
    # python -m sims.NAME (with '-' as '_', or the entry the table names) runs the same subcommand: a thin module
    # calling run_command, or the subcommand's own module
    sub = SUBCOMMANDS[name]
    entry = importlib.import_module(sub.entry_module(name))
    if entry.__name__ != sub.module:
        source = open(entry.__file__, encoding="utf-8").read()
        assert f'run_command("{name}")' in source, entry.__file__
    else:
        assert 'if __name__ == "__main__":' in open(entry.__file__, encoding="utf-8").read()


def test_python_m_sims_spiral_help_is_the_spiral_command():
    done = _run(sys.executable, "-m", "sims.spiral", "--help")
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("usage:") and "--critic" in done.stdout and "Table" in done.stdout


def test_dispatch_reaches_the_subcommand(capsys):
    with pytest.raises(SystemExit) as exit_:
        cli.main(["spiral", "--critic", "nonsense"])
    assert exit_.value.code == 2
    assert "nonsense" in capsys.readouterr().err


REPORTS = ("robust", "faults", "rl", "adaptive", "controllers", "stress_all", "vehicles")


@pytest.mark.parametrize("name", REPORTS)
def test_every_report_study_answers_help(name, capsys):
    # the measurement studies behind the results pages: python -m sims.experiments.reports.NAME
    module = importlib.import_module(f"sims.experiments.reports.{name}")
    with pytest.raises(SystemExit) as exit_:
        module.main(["--help"])
    assert exit_.value.code in (0, None)
    assert capsys.readouterr().out.startswith(f"usage: python -m sims.experiments.reports.{name}")


def test_the_report_list_is_the_package():
    from pathlib import Path

    folder = Path(importlib.import_module("sims.experiments.reports").__file__).parent
    assert sorted(REPORTS) == sorted(p.stem for p in folder.glob("*.py") if p.stem != "__init__")
