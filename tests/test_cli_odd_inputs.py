"""Odd values for every flag of ``python -m sims.fly`` (generated from ``config_options()``), and the odd inputs
of sims.campaign and sims.reproduce: a one-line error naming the flag with exit 2 and nothing written, or
accepted with the value the user typed."""

import math
import os
import socket
import threading
import time
import typing
from pathlib import Path

import pytest

from sims.cli import benchmark
from sims.cli import campaign
from sims.cli import reproduce
from sims.cli import stress
from sims.cli import fly as fly_cli
from sims.cli.flight import config_options
from sims.config.options import flatten

OPTIONS = [info for info in config_options() if info.key not in ("trajectory", "controller")]
NUMERIC = [info for info in OPTIONS if not info.choices and info.type_text not in ("text", "text or none")
           and "true/false" not in info.type_text and not info.type_text.startswith("one of")]
NAMED = [info for info in OPTIONS if info.choices or info.type_text.startswith("one of")
         or "true/false" in info.type_text]


def _flag(info) -> str:
    return info.flags[0] if info.flags else info.flag


CHOICES = {info.key: info for info in config_options() if info.choices}


def _base(info) -> list[str]:
    """Flags that make ``info`` apply: the nearest enclosing choice set to a kind it belongs to."""
    kinds = [k for k in info.applies_to if k]
    if not kinds:
        return []
    parts = info.key.split(".")
    for cut in range(len(parts) - 1, 0, -1):
        parent = CHOICES.get(".".join(parts[:cut]))
        if parent is not None and kinds[0] in parent.choices:
            return [_flag(parent), kinds[0]]
    raise AssertionError(f"no choice encloses {info.key}")


def _run(argv, capsys, cwd):
    """(exit status, stderr) of sims.fly's pre-flight for ``argv``; nothing may be written in ``cwd``."""
    before = sorted(os.listdir(cwd))
    with pytest.raises(SystemExit) as exit_info:
        fly_cli.COMMAND.prepare(argv + ["--no-recording"])
        raise SystemExit(0)
    assert sorted(os.listdir(cwd)) == before, "a refused command wrote something"
    return exit_info.value.code, capsys.readouterr().err


def _assert_refused(info, argv, capsys, cwd, value):
    code, err = _run(argv, capsys, cwd)
    assert code == 2, f"{argv}: accepted {value!r}"
    assert err.count("\n") == 1 and err.startswith("python -m sims.fly: error: "), err
    assert info.key in err or any(flag in err for flag in (info.flag, *info.flags)), err


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.mark.parametrize("info", NUMERIC, ids=lambda i: i.key)
@pytest.mark.parametrize("value", ["nan", "inf", "abc", "", "1,2,x"])
def test_not_a_finite_number_is_refused_naming_the_flag(info, value, capsys, in_tmp):
    if value == "1,2,x" and "numbers" not in info.type_text and "vectors" not in info.type_text:
        value = "1x"
    if value == "" and ("list" in info.type_text or "none" in info.type_text):
        pytest.skip("an empty list is a list; an empty optional number reads as none")
    _assert_refused(info, _base(info) + [_flag(info), value], capsys, in_tmp, value)


@pytest.mark.parametrize("info", NAMED, ids=lambda i: i.key)
def test_an_unknown_name_is_refused_naming_the_flag(info, capsys, in_tmp):
    _assert_refused(info, _base(info) + [_flag(info) if "true/false" not in info.type_text else _flag(info) + "=x",
                                         "no-such-kind"], capsys, in_tmp, "no-such-kind")


def _plain_value(text: str, info):
    hint = info.type
    if "numbers" in info.type_text and "list" not in info.type_text:
        n = int(info.type_text.split()[0])
        return [float(text)] * n, ",".join([text] * n)
    if "list of" in info.type_text:
        if "vectors" in info.type_text:
            width = int(info.type_text.split()[2].split("-")[0])
            return [[float(text)] * width], ",".join([text] * width)
        return [float(text)], text
    if "whole number" in info.type_text:
        return int(float(text)), text
    return float(text), text


@pytest.mark.parametrize("info", NUMERIC, ids=lambda i: i.key)
@pytest.mark.parametrize("text", ["-1", "1e300", "0", "-1e300", "2.5"])
def test_a_number_is_refused_naming_the_flag_or_flown_as_typed(info, text, capsys, in_tmp):
    """Every number either gets a one-line error naming the flag, exit 2, nothing written; or the config
    holds exactly the value typed (no silent clipping or rounding): its documented meaning."""
    expected, typed = _plain_value(text, info)
    argv = _base(info) + [_flag(info), typed]
    before = sorted(os.listdir(in_tmp))
    try:
        _, config, _ = fly_cli.COMMAND.prepare(argv + ["--no-recording"])
    except SystemExit as exit_info:
        err = capsys.readouterr().err
        assert exit_info.code == 2 and err.count("\n") == 1, err
        assert info.key in err or any(flag in err for flag in (info.flag, *info.flags)), err
        assert sorted(os.listdir(in_tmp)) == before
        return
    flown = flatten(config)[info.key]
    if info.meta.get("zero_is_none") and float(text) == 0.0:
        assert flown == "none"  # documented: 0 or none switches it off
    else:
        assert flown == expected, f"{argv} became {flown!r}"


def test_the_numbers_the_issue_listed_are_refused_with_their_flag_and_what_to_do(capsys, in_tmp):
    cases = {
        ("--mass-error", "-1"): "realism.mismatch.mass_error (--mass-error) -1",
        ("--control-delay", "1e9"): "realism.control_delay (--control-delay) 1000000000 periods is more than 1000",
        ("--rotor-time-constant", "0.001"): "plant.rotor_time_constant (--rotor-time-constant) 0.001 s is shorter "
                                            "than the MuJoCo timestep",
        ("--wind", "1e9,0,0"): "realism.wind.steady (--wind) (the wind velocity) must be at most 100 m/s",
        ("--gust-w20", "1e9"): "realism.wind.gust.w20 (--gust-w20)",
        ("--radius", "1e6"): "the reference moves 5e+03 m in one 0.01 s control period",
        ("--start-offset", "1e9,0,0"): "start_offset (--start-offset) puts the vehicle 1e+09 m from",
        ("--plant.timestep", "1e-9"): "plant.timestep (--plant.timestep) 1e-09 s makes",
    }
    for argv, message in cases.items():
        code, err = _run(list(argv), capsys, in_tmp)
        assert code == 2 and message in err, (argv, err)
        assert "ModelMismatch" not in err and "Python" not in err


def test_a_flight_that_diverges_at_once_prints_no_errors_and_no_warnings(capsys, in_tmp):
    """A roll torque of 10 N m (a 40 g vehicle) breaks MuJoCo's state in the first period: clean report."""
    status = fly_cli.main(["--trajectory", "hover", "--disturbance", "white-noise", "--disturbance-std", "1e9",
                           "--no-recording", "--duration", "1", "--metrics", "-"])
    out, err = capsys.readouterr()
    assert status == 1 and err == ""
    assert "no tracking errors: the flight diverged after 0 control periods" in out
    assert "nan" not in out.lower().replace("nan,", "")  # no NaN table
    assert '"rmse_m": {\n    "x": null' in out


# ------------------------------------------------------------------------------------------ sims.campaign
# The engine's numeric flags (--runs, --jobs, --duration, ...) are tested on every command below
# (test_engine_commands_refuse_odd_numbers_alike); here what only sims.campaign has.
@pytest.mark.parametrize("argv, message", [
    (["--runs", "2.5"], "--runs: not a whole number: '2.5'"),
    (["--jobs", "1000"], "--jobs: must be a whole number from 1 to 256"),
    (["--duration", "0"], "--duration: must be > 0 and at most 3600"),
    (["--controllers", ","], "--controllers: no controller given"),
])
def test_campaign_odd_inputs(argv, message, capsys, in_tmp):
    with pytest.raises(SystemExit) as exit_info:
        campaign.main(argv + ["--out", str(in_tmp / "c"), "--no-figures"])
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and message in err and err.count("\n") == 1, err
    assert os.listdir(in_tmp) == []


# The same engine flags on the other commands built on it (sims.cli.common.engine_*: declared once). Each command's
# own spelling of the seed count and the figure switch; the rest of the argv is what it needs to start.
ENGINE_COMMANDS = {
    "campaign": (campaign.main, "--runs", ["--no-figures"]),
    "benchmark": (benchmark.main, "--seeds", ["--no-figure"]),
    "stress": (stress.main, "--seeds", ["--effect", "delay", "--no-figures"]),
}


@pytest.mark.parametrize("command", list(ENGINE_COMMANDS))
@pytest.mark.parametrize("argv, message", [
    (["{seeds}", "0"], "{seeds}: must be a whole number from 1 to 100000"),
    (["{seeds}", "-1"], "{seeds}: must be a whole number from 1 to 100000"),
    (["{seeds}", "1e9"], "{seeds}: must be a whole number from 1 to 100000"),
    (["{seeds}", "nan"], "{seeds}: not a whole number: 'nan'"),
    (["--jobs", "0"], "--jobs: must be a whole number from 1 to 256"),
    (["--jobs", "-3"], "--jobs: must be a whole number from 1 to 256"),
    (["--campaign-seed", "-1"], "--campaign-seed: must be a whole number from 0 to"),
    (["--duration", "-2"], "--duration: must be > 0 and at most 3600"),
    (["--duration", "inf"], "--duration: must be finite"),
    (["--duration", "1e9"], "--duration: must be > 0 and at most 3600"),
    (["--ray-address", "auto"], "--ray-address needs --backend ray"),
])
def test_engine_commands_refuse_odd_numbers_alike(command, argv, message, capsys, in_tmp):
    main, seeds, extra = ENGINE_COMMANDS[command]
    with pytest.raises(SystemExit) as exit_info:
        main([a.format(seeds=seeds) for a in argv] + ["--out", str(in_tmp / "c")] + extra)
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and message.format(seeds=seeds) in err and err.count("\n") == 1, err
    assert os.listdir(in_tmp) == []


def test_campaign_help_shows_single_percent_signs(capsys):
    with pytest.raises(SystemExit):
        campaign.main(["--help"])
    out = capsys.readouterr().out
    assert "95 % confidence" in out and "%%" not in out
    assert "100000" not in out or "--runs" in out


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]  # closed again when the socket is: nothing listens there


@pytest.mark.parametrize("command", list(ENGINE_COMMANDS))
def test_ray_at_a_closed_port_fails_in_seconds_and_leaves_nothing(command, capsys, in_tmp):
    main, seeds, extra = ENGINE_COMMANDS[command]
    port = _closed_port()
    began = time.monotonic()
    with pytest.raises(SystemExit) as exit_info:
        main(["--backend", "ray", "--ray-address", f"127.0.0.1:{port}", seeds, "1", "--out",
              str(in_tmp / "campaigns" / "c")] + extra)
    took = time.monotonic() - began
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and f"no Ray cluster at 127.0.0.1:{port} (connection refused)" in err, err
    assert err.count("\n") == 1 and took < 30.0
    assert os.listdir(in_tmp) == []  # no campaign folder


def test_ray_at_an_open_port_that_is_not_ray_times_out(capsys):
    """A TCP server that accepts and says nothing: ray.init would retry for minutes; the check gives up."""
    from sims.experiments.execution import RayUnreachable, check_ray_address

    server = socket.socket()
    server.bind(("0.0.0.0", 0))
    server.listen(8)
    port = server.getsockname()[1]
    accepted = []
    stop = threading.Event()

    def accept():
        server.settimeout(0.2)
        while not stop.is_set():
            try:
                accepted.append(server.accept()[0])
            except OSError:
                pass

    thread = threading.Thread(target=accept, daemon=True)
    thread.start()
    try:
        began = time.monotonic()
        # Earlier Ray releases retried such a port until the probe was killed (the timeout message); 2.61
        # refuses it at once (an authentication error): either way a RayUnreachable naming the address.
        with pytest.raises(RayUnreachable, match=f"(no Ray cluster answered at 127.0.0.1:{port} within 3 s|"
                                                 f"cannot join the Ray cluster at 127.0.0.1:{port}: )"):
            check_ray_address(f"127.0.0.1:{port}", timeout_s=3.0)
        assert time.monotonic() - began < 10.0
    finally:
        stop.set()
        thread.join()
        for connection in accepted:
            connection.close()
        server.close()


# ----------------------------------------------------------------------------------------- sims.reproduce
@pytest.mark.parametrize("argv, message", [
    (["--out", "/proc/rep"], "--out /proc/rep: cannot write in /proc"),
    (["--out", "/proc/x/rep"], "--out /proc/x/rep: cannot write in /proc"),
    (["--out", "/dev/null/rep"], "--out /dev/null/rep: /dev/null is a file, not a folder"),
    (["--jobs", "0"], "--jobs: must be a whole number from 1 to 256"),
    (["--jobs", "-1"], "--jobs: must be a whole number from 1 to 256"),
    (["--jobs", "x"], "--jobs: not a whole number: 'x'"),
])
def test_reproduce_odd_inputs(argv, message, capsys, in_tmp):
    with pytest.raises(SystemExit) as exit_info:
        reproduce.main(argv)
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and message in err and err.count("\n") == 1, err
    assert "Traceback" not in err and os.listdir(in_tmp) == []


def test_reproduce_into_an_existing_file_or_report(capsys, in_tmp):
    (in_tmp / "file").write_text("x")
    (in_tmp / "report").mkdir()
    (in_tmp / "report" / "report.md").write_text("old")
    for argv, message in ((["--out", "file"], "--out file is a file"),
                          (["--out", "report"], "--out report holds a reproduction report (report.md); pass "
                                                "--overwrite to replace it, or choose another --out")):
        with pytest.raises(SystemExit) as exit_info:
            reproduce.main(argv)
        err = capsys.readouterr().err
        assert exit_info.value.code == 2 and message in err, err
    assert (in_tmp / "report" / "report.md").read_text() == "old"


def test_the_bounds_themselves_are_accepted():
    args = campaign.build_parser().parse_args(["--runs", "100000", "--jobs", "256", "--duration", "3600",
                                               "--campaign-seed", str(2**63 - 1)])
    assert (args.runs, args.jobs, args.duration, args.campaign_seed) == (100000, 256, 3600.0, 2**63 - 1)
    args = campaign.build_parser().parse_args(["--runs", "1", "--jobs", "1", "--duration", "1e-3",
                                               "--campaign-seed", "0"])
    assert (args.runs, args.jobs, args.duration, args.campaign_seed) == (1, 1, 0.001, 0)
    assert campaign.build_parser().parse_args(["--runs", "1e3"]).runs == 1000  # as the config keys accept it


@pytest.mark.parametrize("argv, message", [
    (["--duration", "x"], "--duration: not a number: 'x'"),
    (["--duration", "3600.5"], "--duration: must be > 0 and at most 3600"),
    (["--runs", "100001"], "--runs: must be a whole number from 1 to 100000"),
    (["--jobs", "257"], "--jobs: must be a whole number from 1 to 256"),
])
def test_just_beyond_the_bounds_is_refused(argv, message, capsys):
    with pytest.raises(SystemExit):
        campaign.build_parser().parse_args(argv)
    assert message in capsys.readouterr().err


# --------------------------------------------------------------------------------------------- sims.tune
@pytest.mark.parametrize("argv, message", [
    (["--trials", "0"], "--trials: must be a whole number from 1 to 100000"),
    (["--trials", "1e9"], "--trials: must be a whole number from 1 to 100000"),
    (["--jobs", "1000"], "--jobs: must be a whole number from 1 to 256"),
    (["--seed", "-1"], "--seed: must be a whole number from 0 to"),
    (["--heartbeat", "0"], "--heartbeat: must be > 0 and at most 3600"),
    (["--heartbeat", "nan"], "--heartbeat: must be finite"),
    (["--study", "a/b"], "study name must be a non-empty word without slashes or spaces"),
    (["--folder", "/proc/x"], "--folder /proc/x: cannot write in /proc"),
    (["--storage", "nonsense://x"], "--storage 'nonsense://x' is not a database URL"),
    (["--resume"], "--resume: studies/fuzzy-tpe-quick holds no tuning study to resume; drop --resume to start one"),
])
def test_tune_odd_inputs(argv, message, capsys, in_tmp):
    from sims.cli import tune

    with pytest.raises(SystemExit) as exit_info:
        tune.main(argv + ["--quick", "--no-progress"])
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and message in err and err.count("\n") == 1, err
    assert os.listdir(in_tmp) == []  # no studies/ folder, no database
