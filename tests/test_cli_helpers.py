"""sims.cli.common's argument types, output-path checks, progress bar and exit handling (found by mutation testing)."""

import argparse
import gc
import io

import pytest

from sims.cli.common import (Progress, check_output_path, finite_float, free_path, non_negative_float, non_negative_int,
                      positive_float, positive_int, run_main, start_up, whole_number)


@pytest.mark.parametrize("parse, text, value", [
    (positive_int, "1", 1), (positive_int, "7", 7), (positive_int, "1e3", 1000), (non_negative_int, "0", 0),
    (positive_float, "0.5", 0.5), (non_negative_float, "0", 0.0), (finite_float, "-2.5", -2.5),
    (whole_number, "-4", -4), (whole_number, "2e0", 2),
])
def test_types_accept(parse, text, value):
    result = parse(text)
    assert result == value and type(result) is type(value)


@pytest.mark.parametrize("parse, text, message", [
    (positive_int, "0", "must be a whole number >= 1, got 0"),
    (positive_int, "-1", "must be a whole number >= 1, got -1"),
    (non_negative_int, "-1", "must be a whole number >= 0, got -1"),
    (positive_int, "1.5", "not a whole number: '1.5'"),
    (non_negative_int, "x", "not a whole number: 'x'"),
    (whole_number, "inf", "not a whole number: 'inf'"),
    (positive_float, "0", "must be > 0, got 0"),
    (positive_float, "-1", "must be > 0, got -1"),
    (non_negative_float, "-0.1", "must be >= 0, got -0.1"),
    (finite_float, "nan", "must be finite, got 'nan'"),
    (finite_float, "x", "not a number: 'x'"),
])
def test_types_refuse_with_their_message(parse, text, message):
    with pytest.raises(argparse.ArgumentTypeError) as error:
        parse(text)
    assert str(error.value) == message


def test_free_path_numbers_rather_than_replaces(tmp_path):
    path = tmp_path / "a.rrd"
    assert free_path(path) == path
    path.write_text("1")
    assert free_path(path) == tmp_path / "a-2.rrd"
    (tmp_path / "a-2.rrd").write_text("2")
    assert free_path(path) == tmp_path / "a-3.rrd"


def test_check_output_path_refuses_what_would_destroy_or_fail(tmp_path):
    new = tmp_path / "new.json"
    assert check_output_path(new, overwrite=False, what="metrics") == new
    assert not new.exists()  # the write test leaves nothing behind
    old = tmp_path / "old.json"
    old.write_text("kept")
    with pytest.raises(ValueError, match=rf"^metrics {old} exists; pass --overwrite to replace it"):
        check_output_path(old, overwrite=False, what="metrics")
    assert check_output_path(old, overwrite=True, what="metrics") == old and old.read_text() == "kept"
    with pytest.raises(ValueError, match=rf"^recording path {tmp_path} is a directory$"):
        check_output_path(tmp_path, overwrite=True, what="recording")
    with pytest.raises(ValueError, match=rf"^video folder {tmp_path / 'missing'} does not exist$"):
        check_output_path(tmp_path / "missing" / "v.mp4", overwrite=True, what="video")


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_progress_draws_only_on_a_terminal_and_not_when_quiet():
    terminal = _Terminal()
    bar = Progress("flight", stream=terminal)
    assert bar.callback() is bar
    bar(50, 200)
    bar.close()
    assert "flight" in terminal.getvalue() and "50/200" in terminal.getvalue()
    assert Progress("flight", stream=_Terminal(), quiet=True).callback() is None
    assert Progress("flight", stream=io.StringIO()).callback() is None


def test_run_main_exits_with_the_status_and_a_closed_pipe_quietly(monkeypatch):
    with pytest.raises(SystemExit) as exit_info:
        run_main(lambda: 3)
    assert exit_info.value.code == 3
    # It froze what the process holds (the interpreter's last collection skips it); give it back for the others.
    assert gc.get_freeze_count() > 0
    gc.unfreeze()

    def broken():
        raise BrokenPipeError

    import os
    duplicated = []
    monkeypatch.setattr(os, "dup2", lambda a, b: duplicated.append(b))
    with pytest.raises(SystemExit) as exit_info:
        run_main(broken)
    assert exit_info.value.code == 1 and duplicated
    gc.unfreeze()


def test_start_up_pauses_the_collector_then_freezes_what_it_built_and_restores_its_state():
    assert gc.isenabled()
    frozen = gc.get_freeze_count()
    with start_up():
        assert not gc.isenabled()
        built = [[i] for i in range(5000)]
    assert gc.isenabled() and gc.get_freeze_count() >= frozen + len(built)
    gc.unfreeze()
    gc.disable()  # a caller that had it off keeps it off, even when start-up fails
    try:
        with pytest.raises(RuntimeError), start_up():
            raise RuntimeError
        assert not gc.isenabled()
    finally:
        gc.enable()
        gc.unfreeze()
