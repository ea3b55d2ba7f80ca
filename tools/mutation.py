"""Mutation testing of one core module with its fast tests (mutmut 3), away from the worktree's own files.

    nice -n 19 python tools/mutation.py sims.flight.metrics          # run, then print the score and the survivors
    python tools/mutation.py --list                           # the modules and their test selections

mutmut reads one ``[tool.mutmut]`` table and mutates every file it names; here each module gets its own
folder ``build/mutation/<module>/`` holding links to the packages, tests and docs and a pyproject.toml that
names only that module and the tests that exercise it, so a run takes minutes rather than the whole
suite per mutant. mutmut copies the linked tree into ``build/mutation/<module>/mutants/`` (it never edits
the worktree). Rerunning continues where the last run stopped (mutmut caches each mutant's result).
docs/testing.md explains the scores and the survivors.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: module -> (files to mutate, pytest arguments selecting its fast tests)
MODULES: dict[str, tuple[list[str], list[str]]] = {
    "sims.flight.metrics": (["sims/flight/metrics.py"], ["tests/test_metrics.py"]),
    "sims.flight.loop": (["sims/flight/loop.py"], ["tests/test_divergence.py", "tests/test_flight_loop.py",
                                                  "tests/test_metrics.py", "tests/test_recording_contents.py",
                                                  "tests/test_effect_stages.py"]),
    # the effects the loop applies through its stages (they were the loop's own code before)
    "sims.effects.plan": (["sims/effects/plan.py"], ["tests/test_effect_stages.py", "tests/test_flight_loop.py",
                                                    "tests/test_realism.py", "tests/test_fly.py", "-k",
                                                    "not console_scripts"]),
    "sims.cli.common": (["sims/cli/common.py"], ["tests/test_cli_helpers.py", "tests/test_cli_odd_inputs.py", "-k",
                                   "not number_is_refused and not finite_number and not unknown_name"]),
    # Not: the console-script test (it reads the project's pyproject.toml, which the mutation folder replaces,
    # and runs the scripts in subprocesses) and the Ray tests (sims.campaign's, seconds each).
    "sims.cli.flight": (["sims/cli/flight.py", "sims/cli/flight_outputs.py", "sims/cli/flight_report.py"], ["tests/test_cli_odd_inputs.py", "tests/test_spiral_cli.py",
                                                 "tests/test_fly.py", "-k", "(cli or odd or refused or flag) and "
                                                 "not console_scripts and not ray_at"]),
    "sims.config.options": (["sims/config/options.py"], ["tests/test_config.py", "tests/test_cli_odd_inputs.py"]),
    # The two tests that stream to a `rerun --serve-grpc` subprocess are left out: a mutant forked from mutmut's
    # process after its stats run had opened a gRPC sink hangs in a futex (Rerun's runtime threads are not
    # forked), and each costs 11 s (the wait for the server's file). They compare what the server received
    # with the local file the same mutant wrote; test_recording_layout checks the sinks with a stand-in.
    "sims.output.recording": (["sims/output/recording.py"], ["tests/test_recording_layout.py", "tests/test_recording_contents.py",
                                               "tests/test_recording_stream.py", "-k",
                                               "not sims_fly_streams_live and not grpc_server"]),
    "sims.envs.dm": (["sims/envs/dm.py"], ["tests/test_env.py", "tests/test_divergence.py", "-k", "env or environment"]),
    "sims.plant": (["sims/plant/plant.py", "sims/plant/physics.py", "models/loader.py"],
                   ["tests/test_plant_unit.py", "tests/test_plant_loader.py", "tests/test_plant_compiled.py",
                    "tests/test_model_cache.py", "tests/test_model_xml.py",
                    "tests/test_plant_dynamics.py", "tests/test_plant_inputs.py", "tests/test_plant_native.py",
                    "tests/test_plant_faults.py", "tests/test_divergence.py",
                    *(f"tests/test_realism.py::test_{name}" for name in (
                        "rotor_lag_shorter_than_the_timestep_is_refused", "rotor_speeds_follow_the_first_order_step_response",
                        "a_rotor_already_at_its_command_behaves_as_no_lag",
                        "rotor_lag_and_wind_agree_with_the_analytic_model_and_converge_at_fourth_order",
                        "wind_makes_eq_4_drag_act_on_the_airspeed", "a_vehicle_at_rest_is_pushed_downwind",
                        "wind_without_drag_is_refused")),
                    "-k", "not env and not environment"]),
    "models": (["models/*.py"], ["tests/test_models.py", "tests/test_mixing.py", "tests/test_model_xml.py", "tests/test_plant_dynamics.py"]),
    # test_acnfc_fused runs the interpreted step (the mutated Python) against the compiled kernel, which the
    # default options otherwise take; the compiled-vs-NUMBA_DISABLE_JIT test is left out: its subprocess runs
    # the same mutant (mutmut's environment variable is inherited), so it can kill nothing and costs seconds.
    "acnfc.cascade": (["acnfc/cascade.py"], ["tests/test_cascade_unit.py", "tests/test_cascade.py",
                                             "tests/test_acnfc_closed_loop.py", "tests/test_acnfc_fused.py",
                                             "tests/test_flight_preset.py", "-k", "not compiled_and_interpreted"]),
    "acnfc.critics": (["acnfc/critics.py"], ["tests/test_acnfc_critics.py"]),
    # the output and resume policy and the campaign journal: their unit tests, without the commands' real runs
    "sims.output.policy": (["sims/output/policy.py"], ["tests/test_output_policy.py", "tests/test_outputs_and_resume.py",
                                                       "tests/test_cli_helpers.py",
                                                       "-k", "test_output_policy or found or clear or manifest or "
                                                             "check_folder or check_resumed or check_output_path"]),
    "sims.experiments.store": (["sims/experiments/store.py"], ["tests/test_campaign_store.py",
                                                               "tests/test_outputs_and_resume.py", "-k",
                                                               "test_campaign_store or journal or damaged or tail"]),
    # The configuration tree: its classes' checks, the controllers' and trajectories' choices, the defaults in
    # force (smooth start, variants), the critic file's checks. Not the committed critic files' horizons (they
    # read studies/, which the mutation folder does not link), nor a test that runs sims.fly's main with
    # --recording in-process: its refused command cancels the early-started recording writer without waiting
    # for it (the command exits next), and mutmut 3.10 then reaps that process as if it were a mutant's and
    # stops (KeyError in wait_for_result).
    "sims.config.tree": (["sims/config/tree.py"], ["tests/test_config_tree.py", "tests/test_config.py",
                                                   "tests/test_critic_file.py", "-k",
                                                   "not every_committed_tuned_file and not flight_command_refuses"]),
    # The tuning study: its definition, storage, trials and export, how trials and workers run (test_tuning_workers:
    # in this process, a stand-in objective; work() called directly), and the stale trials' copies (test_tune_retry's
    # SQLite half: the PostgreSQL half starts a server, seconds, and tests the same code). Not the two tests that
    # SIGKILL a subprocess (they kill nothing: the subprocess runs the same mutant) and cost 10 s each, nor those
    # that read the committed studies/.
    "sims.experiments.tuning.study": (["sims/experiments/tuning/study.py"],
                                      ["tests/test_tuning_workers.py", "tests/test_tuning_study.py",
                                       "tests/test_tuning_study_survivors.py",
                                       "tests/test_tune.py", "tests/test_tuning_tables.py", "tests/test_tune_retry.py",
                                       "-k",
                                       "not sigkill and not committed and not postgresql"]),
    # The report's flights, its pooled selection and facts, its stored rows (report_markdown only formats the
    # facts; report_figures only draws). test_tuning_report_facts drives the page assembly in this process on
    # small studies in a temporary folder (flights and figures replaced by stand-ins).
    "sims.experiments.tuning.report": (["sims/experiments/tuning/report.py", "sims/experiments/tuning/report_facts.py",
                                        "sims/experiments/tuning/report_rows.py"],
                                       ["tests/test_tuning_report_facts.py", "tests/test_tuning_report_survivors.py",
                                        # the parser's help text, options and required flags (docs/commands.md)
                                        "tests/test_commands_doc.py::test_the_page_holds_each_commands_help_as_its_"
                                        "parser_prints_it[python -m sims.experiments.tuning.report]",
                                        "tests/test_tuning_selection.py",
                                        "tests/test_tuning_report.py",
                                        "tests/test_tuning_tables.py", "-k", "not committed"]),
}
# studies/ and controllers/: the tuning report's tests report on committed studies and read the tuned design files
LINKED = ("acnfc", "models", "sims", "tests", "docs", "critics", "controllers", "studies", "README.md")


def prepare(module: str) -> Path:
    """``build/mutation/<module>/`` with links to the tree and a pyproject.toml for this module alone."""
    files, tests = MODULES[module]
    folder = ROOT / "build" / "mutation" / module
    folder.mkdir(parents=True, exist_ok=True)
    for name in LINKED:
        link = folder / name
        if not link.exists():
            link.symlink_to(ROOT / name)
    listed = lambda items: "[" + ", ".join(f'"{item}"' for item in items) + "]"  # noqa: E731
    (folder / "pyproject.toml").write_text(
        "# generated by tools/mutation.py: one module and its fast tests\n"
        # A pytest table of its own, so that pytest stops here rather than reading the project's (its -n auto
        # would run the tests in xdist workers, where mutmut's in-process bookkeeping sees none of them).
        "[tool.pytest.ini_options]\n"
        'addopts = ""\n'
        "[tool.mutmut]\n"
        'source_paths = ["acnfc", "models", "sims"]\n'
        f"only_mutate = {listed(files)}\n"
        # numba compiles the plant's passive callback: mutmut's trampolines cannot be compiled
        'do_not_mutate = ["sims/plant/native.py"]\n'
        f"pytest_add_cli_args_test_selection = {listed(tests)}\n"
        'pytest_add_cli_args = ["-p", "no:cacheprovider", "-x", "-q"]\n'
        "use_git_change_detection = false\n"
        # mutmut's wall-clock limit is (estimated test time + timeout_constant) * 15; at nice 19 on a loaded
        # machine a mutant's process can wait longer than that for the CPU, and a starved mutant would
        # count as a timeout (killed). 10 s makes it 150 s and more: only a real hang gets there.
        "timeout_constant = 10.0\n"
        'also_copy = ["docs", "critics", "controllers", "studies", "README.md"]\n')  # critics/: test_config reads the paper's critic file
    return folder


def run(module: str, jobs: int) -> int:
    folder = prepare(module)
    mutmut = Path(sys.executable).with_name("mutmut")
    env = dict(os.environ, PYTHONPATH="")  # the mutants/ copy, not the editable install, must be imported
    status = subprocess.call([str(mutmut), "run", "--max-children", str(jobs)], cwd=folder, env=env)
    results = subprocess.run([str(mutmut), "results", "--all", "true"], cwd=folder, env=env, capture_output=True,
                             text=True).stdout
    counts: dict[str, int] = {}
    for line in results.splitlines():
        match = re.match(r"\s*(\S+): (.+)$", line)
        if match:
            counts[match.group(2).strip()] = counts.get(match.group(2).strip(), 0) + 1
    # A mutant that crashes the test process (mutmut's "segfault": SIGSEGV or SIGKILL) fails the run as surely
    # as a failing assertion; numba-compiled kernels given a wrong buffer size crash rather than raise.
    killed = counts.get("killed", 0) + counts.get("timeout", 0) + counts.get("segfault", 0)
    total = sum(counts.values()) - counts.get("not checked", 0)
    print(f"{module}: {counts}")
    if total:
        print(f"{module}: {killed} of {total} mutants killed ({100.0 * killed / total:.1f} %); survivors: "
              f"cd {folder} && mutmut results; mutmut show NAME")
    return status


def main() -> int:
    parser = argparse.ArgumentParser(description="mutation testing of one core module (mutmut 3)")
    parser.add_argument("module", nargs="?", choices=list(MODULES))
    parser.add_argument("--jobs", type=int, default=1, help="mutants tested at once (default 1: a shared machine)")
    parser.add_argument("--list", action="store_true", help="print the modules and their test selections")
    args = parser.parse_args()
    if args.list or args.module is None:
        for name, (files, tests) in MODULES.items():
            print(f"{name:18s} {' '.join(files)}  <-  pytest {' '.join(tests)}")
        return 0
    return run(args.module, args.jobs)


if __name__ == "__main__":
    sys.exit(main())
