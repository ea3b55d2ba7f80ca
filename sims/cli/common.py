"""Argument helpers shared by the runnable scenarios: typed parsers, output paths, a progress bar."""

from __future__ import annotations

import argparse
import gc
import math
import os
import signal
import sys
import tempfile
from contextlib import contextmanager
from pathlib import Path

from sims.output.progress import Progress  # the commands' progress bar, kept importable from here
from typing import TYPE_CHECKING, Callable, Iterator, Sequence

if TYPE_CHECKING:
    from sims.output.policy import CommandOutputs

__all__ = [
    "ArgumentParser",
    "add_engine_arguments",
    "run_main",
    "OutputPathError",
    "Progress",
    "ENGINE_LIMITS",
    "check_engine_arguments",
    "check_output_folder",
    "engine_duration",
    "engine_jobs",
    "engine_seed",
    "engine_seeds",
    "check_output_path",
    "check_writable_folder",
    "finite_float",
    "float_in",
    "free_path",
    "interrupted_line",
    "stop_if_interrupted",
    "int_in",
    "non_negative_float",
    "non_negative_int",
    "positive_float",
    "positive_int",
    "whole_number",
]


class ArgumentParser(argparse.ArgumentParser):
    """argparse with a one-line error: ``prog: error: what is wrong (see --help)``, exit status 2, and
    ``--version`` (``sims.version``)."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        from sims.version import add_version_argument

        add_version_argument(self)

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def finite_float(text: str) -> float:
    """argparse type: any finite number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return value


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    value = finite_float(text)
    if value <= 0.0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def non_negative_float(text: str) -> float:
    """argparse type: a finite number >= 0."""
    value = finite_float(text)
    if value < 0.0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return value


def whole_number(text: str) -> int:
    """argparse type: a whole number, also written as ``1e3`` (as the configuration keys accept it)."""
    try:
        return int(text)
    except ValueError:
        pass
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if not (math.isfinite(value) and value.is_integer()):
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}")
    return int(value)


def non_negative_int(text: str) -> int:
    """argparse type: a whole number >= 0."""
    value = whole_number(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 0, got {text}")
    return value


def positive_int(text: str) -> int:
    """argparse type: a whole number >= 1."""
    value = whole_number(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 1, got {text}")
    return value


def int_in(low: int, high: int, why: str) -> Callable[[str], int]:
    """argparse type: a whole number from ``low`` to ``high``; ``why`` says what the upper bound protects."""

    def parse(text: str) -> int:
        value = whole_number(text)
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"must be a whole number from {low} to {high} ({why}), got {text}")
        return value

    return parse


def float_in(low: float, high: float, why: str) -> Callable[[str], float]:
    """argparse type: a finite number in (``low``, ``high``]; ``why`` says what the upper bound protects."""

    def parse(text: str) -> float:
        value = finite_float(text)
        if not low < value <= high:
            raise argparse.ArgumentTypeError(f"must be > {low:g} and at most {high:g} ({why}), got {text}")
        return value

    return parse


class OutputPathError(ValueError):
    """An output file that cannot or must not be written."""


def check_output_path(path: Path, *, overwrite: bool, what: str) -> Path:
    """The output policy for one file (``sims.output.policy.check_file``), before any work is done.

    Raises:
      OutputPathError: the folder is missing, the path is a folder, the file exists and ``overwrite`` is off, or
        it cannot be written.
    """
    from sims.output.policy import OutputRefused, check_file

    try:
        return check_file(path, overwrite=overwrite, what=what)
    except OutputRefused as error:
        raise OutputPathError(str(error)) from None


def check_writable_folder(folder: Path, *, what: str) -> Path:
    """Checks, before any work is done, that the folder ``folder`` exists or can be created and written.

    Raises:
      ValueError: naming ``what`` (the flag): the path is a file, or the nearest existing folder above it
        cannot be written.
    """
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"{what} {folder} is a file, not a folder")
    existing = folder
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise ValueError(f"{what} {folder}: {existing} is a file, not a folder")
    try:  # a real write test: permission bits say little when running as root
        with tempfile.TemporaryFile(dir=existing):
            pass
    except OSError as error:
        raise ValueError(f"{what} {folder}: cannot write in {existing}: {error.strerror}") from None
    return folder


def free_path(path: Path) -> Path:
    """``path`` if it does not exist yet, else the first ``stem-N.suffix`` that does not (N = 2, 3, ...).

    Default output names use this so that running a scenario twice never replaces an earlier result.
    """
    if not path.exists():
        return path
    n = 2
    while True:
        candidate = path.with_name(f"{path.stem}-{n}{path.suffix}")
        if not candidate.exists():
            return candidate
        n += 1


@contextmanager
def start_up() -> Iterator[None]:
    """The cyclic garbage collector paused while a command starts (imports, MuJoCo model, numba's kernels).

    Start-up builds a few hundred thousand objects that live as long as the process (numba's typing and
    lowering registries above all) and no garbage cycles worth collecting; the collector's full passes over them
    cost a single flight 0.15-0.2 s of its ~1.5 s (python benchmarks/bench_startup.py). Afterwards they are
    frozen (``gc.freeze``: later full passes skip them) and collection resumes; ``unfreeze`` at the end of the
    command gives them back to the collector for callers that go on (tests calling ``main``).
    """
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        gc.freeze()
        if enabled:
            gc.enable()


def run_main(main: Callable[[], int], *, prog: str | None = None) -> None:
    """Runs a command's ``main`` and exits with its status; a closed pipe (``| head``) ends it quietly.

    An interrupt (SIGINT, or SIGTERM under ``sims.experiments.interrupts``) that the command did not report
    itself (the long commands report what they saved) gives one line and exit status 130, not a traceback. One
    that arrived after the command's last step is reported too, with the same status: the command was asked
    to stop, and did only after finishing.
    """
    from sims.experiments import interrupts

    prog = prog or os.path.basename(sys.argv[0])
    try:
        status = main()
        sys.stdout.flush()
        if interrupts.received() is not None and status != interrupts.EXIT_STATUS:
            print(f"{prog}: interrupted ({signal.Signals(interrupts.received()).name}) as it finished: its results "
                  f"are complete", file=sys.stderr)
            status = interrupts.EXIT_STATUS
    except KeyboardInterrupt as stop:
        print(f"{prog}: interrupted ({interrupts.signal_name(stop)})", file=sys.stderr)
        status = interrupts.EXIT_STATUS
    except BrokenPipeError:
        # Python would print a traceback when it flushes stdout at exit; point stdout at /dev/null instead.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        status = 1
    # The interpreter's last collection at exit walks every object numba, MuJoCo and Rerun built, to free
    # memory the process is about to give back whole: 0.3-0.4 s of a single flight's command. Frozen objects are
    # skipped by it; everything else of shutdown (atexit handlers, buffered files, module teardown) still runs.
    gc.freeze()
    sys.exit(status)


def stop_if_interrupted(prog: str) -> None:
    """Before a long command writes anything: exits with status 130 and one line if SIGINT or SIGTERM arrived
    meanwhile (during its imports, say: ``sims.experiments.interrupts`` kept it)."""
    from sims.experiments import interrupts

    if interrupts.received() is not None:
        print(f"{prog}: interrupted ({signal.Signals(interrupts.received()).name}) before it began; nothing was "
              f"written", file=sys.stderr)
        raise SystemExit(interrupts.EXIT_STATUS)


def interrupted_line(prog: str, stop: KeyboardInterrupt, saved: str, argv: Sequence[str]) -> str:
    """The line a long command prints when interrupted: which signal, what is ``saved``, the command that resumes.

    ``argv``: the command's arguments, repeated with ``--resume`` (``--overwrite`` dropped).
    """
    from sims.experiments import interrupts

    return (f"{prog}: interrupted ({interrupts.signal_name(stop)}); {saved}; continue with: "
            f"{interrupts.resume_command(prog, argv)}")


class _EngineLimits:
    """Upper bounds of the campaign engine's numeric flags (sims.campaign, sims.benchmark, sims.stress), each
    with what it protects: an error names it."""

    runs = 100_000  # seeds per scenario and controller: 1e5 runs of 40 s are already days of CPU
    jobs = 256  # worker processes: each holds MuJoCo and the compiled kernels (about 150 MB)
    duration_s = 3600.0  # the flight commands' limit: a flight keeps every period in memory
    seed = 2**63 - 1  # numpy's SeedSequence takes any, FlightConfig.seed stops here


ENGINE_LIMITS = _EngineLimits()
#: argparse types of the engine's flags, declared once for every command on it.
engine_seeds = int_in(1, ENGINE_LIMITS.runs, "more would take days of CPU")
engine_jobs = int_in(1, ENGINE_LIMITS.jobs, "each worker holds MuJoCo and the kernels")
engine_duration = float_in(0.0, ENGINE_LIMITS.duration_s, "a flight keeps every period in memory")
engine_seed = int_in(0, ENGINE_LIMITS.seed, "a 64-bit seed")


def add_engine_arguments(parser: argparse.ArgumentParser, *, noun: str, out_default: Path | None,
                         out_help: str, retry_errors: bool = True, overwrite: bool = True) -> argparse._ArgumentGroup:
    """The campaign engine's flags, the same in every command on it (campaign, benchmark, stress): where and
    how it flies (``--backend``, ``--jobs``, ``--ray-address``) and its folder (``--out``, ``--resume``,
    ``--retry-errors``, ``--overwrite``; ``check_engine_arguments`` checks them). Returns the output group,
    for the command's own output flags."""
    how = parser.add_argument_group("where and how")
    how.add_argument("--backend", choices=("local", "ray"), default="local",
                     help="local: a process pool on this machine (default); ray: a Ray cluster")
    how.add_argument("--jobs", type=engine_jobs, default=os.cpu_count() or 1, metavar="N",
                     help="local worker processes, or the CPUs of a Ray instance started here (default: all cores)")
    how.add_argument("--ray-address", metavar="ADDRESS",
                     help="Ray cluster to join (auto, ray://head:10001); default: start a local instance")
    out = parser.add_argument_group("output")
    out.add_argument("--out", type=Path, default=out_default, metavar="DIR", help=out_help)
    out.add_argument("--resume", action="store_true",
                     help=f"continue the {noun} in --out: fly only what is missing (the same settings; a budget "
                          f"may grow, never shrink)")
    if retry_errors:
        out.add_argument("--retry-errors", action="store_true",
                         help="with --resume: fly flights recorded as errors again")
    if overwrite:
        out.add_argument("--overwrite", action="store_true",
                         help="replace this command's results in --out (only its files: the folder's others stay)")
    out.add_argument("--quiet", action="store_true", help="print nothing but errors")
    return out


def check_output_folder(parser: argparse.ArgumentParser, outputs: "CommandOutputs", folder: Path, *,
                        resume: bool = False, overwrite: bool = False) -> None:
    """The output and resume policy (``sims.output.policy.check_folder``) for the folder ``folder`` of a command
    writing ``outputs``: a refusal is one line and exit status 2, before anything is written."""
    from sims.output.policy import OutputRefused, check_folder

    try:
        check_folder(outputs, folder, resume=resume, overwrite=overwrite)
    except OutputRefused as error:
        parser.error(str(error))


def check_engine_arguments(parser: argparse.ArgumentParser, args: argparse.Namespace, *, figures: bool,
                           figures_hint: str) -> None:
    """The checks every command on the campaign engine makes before it writes anything (exit 2 on failure); its
    folder's are the output policy's (``check_output_folder``).

    ``args`` holds the engine's options (``resume``, ``overwrite``, ``retry_errors``, ``backend``,
    ``ray_address``); ``figures`` says whether matplotlib will be needed, ``figures_hint`` how to do without.
    """
    if getattr(args, "retry_errors", False) and not args.resume:
        parser.error("--retry-errors needs --resume")
    if args.ray_address is not None and args.backend != "ray":
        parser.error("--ray-address needs --backend ray")
    if args.backend == "ray":
        try:
            import ray  # noqa: F401
        except ImportError:
            parser.error("--backend ray needs Ray: pip install 'ray>=2.40'")
    if figures:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            parser.error(figures_hint)
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        parser.error("the results table needs pyarrow: pip install pyarrow")
    if args.backend == "ray" and args.ray_address is not None:
        # Before any folder exists: ray.init retries a dead address for minutes without a word, and a
        # failed command must leave nothing behind (check_ray_address answers within 15 s).
        from sims.experiments.execution import RayUnreachable, check_ray_address

        try:
            check_ray_address(args.ray_address)
        except RayUnreachable as error:
            parser.error(str(error))


def flag_given(argv: Sequence[str], flag: str) -> bool:
    """Whether ``flag`` was typed in ``argv`` (``--seed 3`` or ``--seed=3``), not left at its default."""
    return any(a == flag or a.startswith(flag + "=") for a in argv)


def check_storage(parser: argparse.ArgumentParser, storage: str | None) -> None:
    """``parser.error`` (one line, exit 2, nothing written) for a ``--storage`` URL that sqlalchemy cannot
    open, or a SQLite file whose folder is missing or cannot be written (SQLite creates the file but not its
    folder, and says only "unable to open database file" deep in a traceback). None: the default storage."""
    if storage is None:
        return
    import sqlalchemy

    try:
        url = sqlalchemy.engine.make_url(storage)
        url.get_dialect()
    except Exception as error:  # noqa: BLE001 - sqlalchemy's URL and plugin errors have no common base
        parser.error(f"--storage {storage!r} is not a database URL sqlalchemy can open "
                     f"({type(error).__name__}: {str(error).splitlines()[0]})")
    if url.get_backend_name() != "sqlite" or url.database in (None, "", ":memory:") or \
            url.database.startswith("file:"):
        return
    folder = Path(url.database).parent
    if not folder.is_dir():
        state = "is not a folder" if folder.exists() else "does not exist"
        parser.error(f"--storage {storage}: folder {folder} {state}")
    try:  # a real write test: permission bits say little when running as root
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as error:
        parser.error(f"--storage {storage}: cannot write in {folder}: {error.strerror}")
