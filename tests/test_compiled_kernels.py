"""The ahead-of-time compiled kernels (acnfc/kernels/aot.py, sims/cli/build_kernels.py) and the early recording writer.

The install builds ``acnfc._compiled`` and ``sims._compiled`` (setup.py); a flight command then imports no
numba. The modules are compiled by numba from the same sources its JIT compiles, so a flight is the same bit
for bit either way: flown here once in a process that uses the modules and once with ``ACNFC_JIT=1`` (numba's
JIT), every ``FlightResult`` array compared with ``==``. (tests/test_fastloop.py compares the compiled loop with
the interpreted one, and tests/test_acnfc_fused.py the fused kernel with the Python cascade: with the modules
built, those run the modules too.)
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import pytest

from acnfc.kernels import aot as _aot
from sims.cli import build_kernels as compile_kernels
from sims.output.writer import start_early, take_early

ROOT = Path(__file__).resolve().parents[1]
BUILT = all(compile_kernels.output_path(package).exists() for package in ("acnfc", "sims"))
needs_modules = pytest.mark.skipif(not BUILT, reason="the ahead-of-time modules are not built here "
                                                     "(python -m sims.compile_kernels)")

# Flown in both processes: the README's spiral (40 s, Table 9 disturbance), the PD critic, the flight preset
# with its tuned critic on a smoothly started circle, that flight with every realism effect and the rotor lag
# at once, and the same through the interpreted loop (packed_step and the passive callback without fly_periods).
_CHILD = textwrap.dedent("""
    import dataclasses, os, pickle, sys
    from acnfc.kernels import fused as _fused
    from acnfc.cascade import CascadeOptions
    from acnfc.critics import Critic
    from sims.flight import compiled as fastloop
    from sims.config.tree import ACNFCController, FlightConfig
    from sims.effects.disturbance import WhiteNoiseRollMoment
    from sims.plant import PlantOptions, native
    from sims.effects.realism import ModelMismatch, Realism, SensorNoise
    from sims.flight.run import run_flight
    from sims.trajectory import Circle, Spiral
    from sims.effects.wind import LowAltitudeGust, Wind

    def spiral(critic, seed, duration):
        return FlightConfig(trajectory=Spiral(), controller=ACNFCController(critic), disturbance=WhiteNoiseRollMoment(),
                            seed=seed, duration=duration)

    everything = dict(realism=Realism(sensor_noise=SensorNoise(position_std=0.01, velocity_std=0.02,
                                                               attitude_std=0.005, rate_std=0.05),
                                      control_delay=2, wind=Wind(steady=(1.0, 0.0, 0.0), gust=LowAltitudeGust(w20=7.7)),
                                      mismatch=ModelMismatch(mass_error=0.2)),
                      plant=PlantOptions(rotor_time_constant=0.015))
    preset = FlightConfig(trajectory=Circle(), smooth_start=1.0, disturbance=WhiteNoiseRollMoment(), duration=3.0,
                          seed=2, controller=ACNFCController(Critic.FUZZY, CascadeOptions.flight(),
                                                             critic_params="critics/fuzzy-tuned.toml"))
    configs = [spiral(Critic.FUZZY, 1, 40.0), spiral(Critic.PD, 3, 3.0), preset,
               dataclasses.replace(preset, seed=4, **everything)]
    results = [run_flight(config) for config in configs]
    os.environ[fastloop.ENV_INTERPRETED] = "1"
    results.append(run_flight(configs[-1]))
    paths = (type(fastloop._compiled().run).__module__, type(native.passive_callback()).__name__,
             type(getattr(_fused.packed_step, "aot", None) or _fused.packed_step).__name__, "numba" in sys.modules)
    with open(sys.argv[1], "wb") as file:
        pickle.dump((paths, results), file)
""")


def _fly_in_child(tmp_path: Path, name: str, **environment: str):
    out = tmp_path / f"{name}.pickle"
    env = {k: v for k, v in os.environ.items() if k != _aot.ENV_JIT}
    subprocess.run([sys.executable, "-c", _CHILD, str(out)], cwd=ROOT, check=True, timeout=600,
                   env=dict(env, MUJOCO_GL="disable", **environment))
    with out.open("rb") as file:
        return pickle.load(file)


@pytest.mark.long
@needs_modules
def test_the_compiled_modules_fly_as_numbas_jit_bit_for_bit(tmp_path):
    (aot_paths, aot), (jit_paths, jit) = _fly_in_child(tmp_path, "aot"), _fly_in_child(tmp_path, "jit", ACNFC_JIT="1")
    # each process flew the path it was meant to: the modules without numba, numba's dispatcher and cfunc
    assert aot_paths == ("builtins", "CompiledCallback", "builtin_function_or_method", False), aot_paths
    assert jit_paths[1:] == ("CFunc", "CPUDispatcher", True) and jit_paths[0].startswith("numba"), jit_paths
    assert len(aot) == len(jit) == 5
    for a, j in zip(aot, jit):
        a.timing.clear(), j.timing.clear()  # wall times: the one field that may differ
        assert a == j
    assert [r.n_periods for r in aot] == [4000, 300, 300, 300, 300]
    assert aot[-1] == aot[-2]  # and the interpreted loop (packed_step, the callback alone) flies it the same


@needs_modules
def test_a_spiral_command_imports_neither_numba_nor_scipy_linalg():
    # What the modules are for: the command's start without numba (~0.5 s with scipy.linalg).
    script = ("import runpy, sys\n"
              "sys.argv = ['sims.spiral', '--critic', 'fuzzy', '--duration', '2', '--no-recording', '--quiet']\n"
              "try:\n    runpy.run_module('sims.spiral', run_name='__main__')\nexcept SystemExit as e:\n"
              "    assert e.code in (0, None), e.code\n"
              "print(sorted(m for m in ('numba', 'llvmlite', 'scipy.linalg', 'rerun') if m in sys.modules))")
    env = {k: v for k, v in os.environ.items() if k != _aot.ENV_JIT}
    done = subprocess.run([sys.executable, "-W", "error::RuntimeWarning", "-c", script], cwd=ROOT, check=True,
                          capture_output=True, text=True, env=dict(env, MUJOCO_GL="disable"))
    assert done.stdout.strip().splitlines()[-1] == "[]", done.stdout + done.stderr


@needs_modules
def test_the_modules_carry_the_digest_of_these_sources():
    for package in ("acnfc", "sims"):
        compiled = _aot.module(package)
        assert compiled is not None, f"{package}._compiled is stale: python -m sims.compile_kernels"
        assert compiled.source_digest() == _aot.source_digest(package)


@needs_modules
def test_a_callback_built_for_another_mujoco_layout_is_passed_over_for_numbas(tmp_path):
    # As if the module were built against another MuJoCo: its callback reports other struct offsets. The plant
    # must warn and fly numba's callback, the same flight as the module's (run in a child: MuJoCo's passive
    # callback is one per process).
    script = textwrap.dedent("""
        import pickle, sys, warnings
        from sims.plant import native
        real = native._compiled_layout
        native._compiled_layout = lambda callback: (tuple(x + 1 for x in real(callback))
                                                    if isinstance(callback, native.CompiledCallback) else real(callback))
        from sims.config.tree import FlightConfig
        from sims.flight.run import run_flight
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            result = run_flight(FlightConfig(duration=2.0))
        result.timing.clear()
        with open(sys.argv[1], "wb") as file:
            pickle.dump((type(native.passive_callback()).__name__, [str(w.message) for w in caught], result), file)
    """)
    out = tmp_path / "layout.pickle"
    env = {k: v for k, v in os.environ.items() if k != _aot.ENV_JIT}
    subprocess.run([sys.executable, "-c", script, str(out)], cwd=ROOT, check=True, timeout=600,
                   env=dict(env, MUJOCO_GL="disable"))
    with out.open("rb") as file:
        kind, messages, result = pickle.load(file)
    from sims.config.tree import FlightConfig
    from sims.flight.run import run_flight

    assert kind == "CFunc"
    assert any("compiled for another MuJoCo struct layout" in m and "python -m sims.compile_kernels" in m
               for m in messages), messages
    here = run_flight(FlightConfig(duration=2.0))
    here.timing.clear()
    assert result == here and result.n_periods == 200


def test_a_module_built_from_other_sources_is_passed_over_with_a_warning(monkeypatch):
    if not BUILT:
        pytest.skip("the ahead-of-time modules are not built here")
    real = _aot.source_digest
    monkeypatch.setattr(_aot, "source_digest", lambda package: real(package) ^ 1)  # as after an edit
    _aot.module.cache_clear()
    try:
        with pytest.warns(RuntimeWarning, match=r"built from other versions of acnfc/kernels/fused\.py.*"
                                                r"python -m sims\.compile_kernels"):
            assert _aot.module("acnfc") is None
    finally:
        _aot.module.cache_clear()


def test_acnfc_jit_switches_the_modules_off(monkeypatch):
    monkeypatch.setenv(_aot.ENV_JIT, "1")
    _aot.module.cache_clear()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            assert _aot.module("acnfc") is None and _aot.module("sims") is None
    finally:
        _aot.module.cache_clear()


def test_the_digest_follows_every_source_file(tmp_path, monkeypatch):
    # A copy of the tree's sources: changing any one byte of any listed file changes the digest.
    for name in _aot.SOURCES["sims"]:
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_bytes((ROOT / name).read_bytes())
    monkeypatch.setattr(_aot, "_ROOT", tmp_path)
    before = _aot.source_digest("sims")
    assert before == _aot.source_digest("sims") and 0 <= before < 2**62
    for name in _aot.SOURCES["sims"]:
        original = (tmp_path / name).read_bytes()
        (tmp_path / name).write_bytes(original + b"\n")
        assert _aot.source_digest("sims") != before, name
        (tmp_path / name).write_bytes(original)
    assert _aot.source_digest("sims") == before


@pytest.mark.parametrize("argv, message", [
    (["--output-dir"], "expected one argument"),
    (["--bogus"], "unrecognized arguments: --bogus"),
])
def test_compile_kernels_bad_arguments_exit_2(argv, message, capsys):
    with pytest.raises(SystemExit) as exit_info:
        compile_kernels.main(argv)
    assert exit_info.value.code == 2 and message in capsys.readouterr().err


def test_compile_kernels_refuses_an_output_dir_that_is_a_file(tmp_path, capsys):
    target = tmp_path / "file"
    target.write_text("mine")
    with pytest.raises(SystemExit) as exit_info:
        compile_kernels.main(["--output-dir", str(target)])
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and "is a file, not a folder" in err and err.count("\n") == 1, err
    assert target.read_text() == "mine"


# ------------------------------------------------------------------------------------ the early writer
@pytest.mark.parametrize("argv", [
    ["--help"], ["-h"], ["--critic", "fuzzy", "--no-recording"], ["--no-rec"], ["--spawn"], ["--conn=x"],
    ["--render"], ["--he"],
])
def test_no_early_writer_where_the_command_writes_no_recording_after_the_flight(argv):
    start_early(argv)
    assert take_early() is None


@pytest.mark.parametrize("argv", [[], ["--critic", "fuzzy"], ["--recording", "x.rrd"], ["--", "--no-recording"]])
def test_an_early_writer_where_a_recording_may_be_written(argv):
    start_early(argv)
    writer = take_early()
    try:
        assert writer is not None and writer._process.poll() is None
        assert take_early() is None  # taken once
    finally:
        writer.cancel()


def test_refused_arguments_cancel_the_early_writer_and_write_nothing(tmp_path):
    recording = tmp_path / "x.rrd"
    done = subprocess.run([sys.executable, "-m", "sims.spiral", "--duration", "0.5", "--seed", "-3", "--recording",
                           str(recording)], cwd=ROOT, capture_output=True, text=True,
                          env=dict(os.environ, MUJOCO_GL="disable"), timeout=120)
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and "seed (--seed)" in done.stderr, done.stderr
    assert not recording.exists()
    done = subprocess.run([sys.executable, "-m", "sims.spiral", "--duration", "0.5", "--quiet", "--recording",
                           str(recording)], cwd=ROOT, capture_output=True, text=True,
                          env=dict(os.environ, MUJOCO_GL="disable"), timeout=120)
    assert done.returncode == 0, done.stderr
    assert recording.stat().st_size > 10_000
