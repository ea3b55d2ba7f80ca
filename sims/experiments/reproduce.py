"""Reproduce Tables 8-10: four spiral flights, the side-by-side table, a Markdown report with figures.

    python -m sims.reproduce                      # writes docs/reproduction/ (refuses to replace it)
    python -m sims.reproduce --overwrite          # regenerate the committed report
    python -m sims.reproduce --out /tmp/repro --no-sensitivity

Every number in the report is measured by this command on the code it runs; nothing is typed in by hand
except the paper's own values (``sims.flight.metrics.PAPER_RMSE_M``).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from acnfc.baselines import BASELINES, Baseline
from acnfc.cascade import AttitudeOutput, CascadeOptions, ErrorRate, PositionOutput, Seed, ThrustOutput, YJacobian
from acnfc.critics import Aggregation, Critic, Implication, MamdaniOptions
from acnfc.learning import LearningRateMode
from sims.config.markdown import table
from sims.output.policy import CommandOutputs, clear, record
from sims.output.progress import Progress
from sims.config.tree import ACNFCController, BaselineController, FlightConfig, Start
from sims.effects.disturbance import WhiteNoiseRollMoment
from sims.experiments.cells import flight_of
from sims.flight.metrics import PAPER_CHANGE_PERCENT, PAPER_RMSE_M, rmse, summary
from sims.flight.result import FlightResult, Outcome
from sims.experiments import interrupts
from sims.experiments.execution import execute_in_order
from sims.flight.run import run_flight
from sims.trajectory import Spiral

__all__ = ["CASES", "reproduce", "sensitivity_rows", "table10"]

#: The paper's four cases: (critic, disturbed).
CASES: tuple[tuple[Critic, bool], ...] = (
    (Critic.PD, False), (Critic.FUZZY, False), (Critic.PD, True), (Critic.FUZZY, True),
)


@dataclass(frozen=True)
class Row:
    """One line of the sensitivity table: a name, what it changes, and the configs of the four cases."""

    name: str
    change: str
    configs: tuple[FlightConfig, ...]


def _case(critic: Critic, disturbed: bool, *, cascade: CascadeOptions | None = None,
          noise: WhiteNoiseRollMoment = WhiteNoiseRollMoment(), **changes: object) -> FlightConfig:
    """One of the four cases: Eq. 20's spiral (R 10 m, w 0.5 rad/s, c 1 m/s) for 40 s from rest, flown by the
    ACNFC with ``critic``'s critics in ``cascade`` (default: the reproduction set), with ``noise`` as Table 9's
    roll moment m_x when ``disturbed``; ``changes`` are further ``FlightConfig`` fields."""
    controller = ACNFCController(critic, cascade if cascade is not None else CascadeOptions())
    return FlightConfig(trajectory=Spiral(), controller=controller, disturbance=noise if disturbed else None,
                        **changes)  # type: ignore[arg-type]


def _row(name: str, change: str, **changes: object) -> Row:
    return Row(name, change, tuple(_case(c, d, **changes) for c, d in CASES))


def sensitivity_rows() -> list[Row]:
    """The default, then one open choice changed at a time (docs/reproduction report, section 3)."""
    base = CascadeOptions()

    def option(name: str, change: str, **fields_: object) -> Row:
        return _row(name, change, cascade=base.replace(**fields_))

    stronger = flight_of("roll-moment-x4").disturbance  # the registry's cell (docs/cells.md)
    return [
        _row("default", "the reproduction option set (CascadeOptions())"),
        option("seed", "consequents start at zero", seed=Seed.ZERO),
        option("tilt_limit", "no tilt limit", tilt_limit=None),
        option("tilt_limit", "tilt limit 0.6 rad", tilt_limit=0.6),
        option("attitude_learning", "attitude nets learn per sample (eta not scaled by dt)",
               attitude_learning=LearningRateMode.PER_SAMPLE),
        option("attitude_output", "attitude nets in rad/s^2, per sample (the 'robust' set)",
               attitude_output=AttitudeOutput.ANGULAR_ACCELERATION, attitude_learning=LearningRateMode.PER_SAMPLE),
        option("position_learning", "x, y, z nets learn per second (eta dt)",
               position_learning=LearningRateMode.PER_SECOND),
        option("position_output", "x, y nets output m/s^2 (theta_d = a_x/g), consistent y sign",
               position_output=PositionOutput.ACCELERATION),
        option("y_jacobian", "x, y nets in m/s^2 with the paper's y sign -1",
               position_output=PositionOutput.ACCELERATION, y_jacobian=YJacobian.PAPER),
        option("thrust_output", "z net outputs U1 in N (no gravity feed-forward)",
               thrust_output=ThrustOutput.FORCE),
        option("reference_feedforward", "reference acceleration added to x, y, z commands",
               reference_feedforward=True),
        option("yaw_rotation", "x/y commands rotated by psi", yaw_rotation=True),
        option("error_rate", "e_dot by finite difference", error_rate=ErrorRate.FINITE_DIFFERENCE),
        option("mamdani", "product implication in the fuzzy critics",
               mamdani=MamdaniOptions(implication=Implication.PRODUCT)),
        option("mamdani", "bounded-sum aggregation in the fuzzy critics",
               mamdani=MamdaniOptions(aggregation=Aggregation.BOUNDED_SUM)),
        option("mamdani", "sum aggregation in the fuzzy critics", mamdani=MamdaniOptions(aggregation=Aggregation.SUM)),
        _row("start", "start on the reference with its velocity", start=Start.ON_REFERENCE),
        _row("disturbance", f"m_x std x4 ({stronger.std:g} N m)", noise=stronger),
        _row("variant", "the literal reading (CascadeOptions.literal())", cascade=CascadeOptions.literal()),
    ]


def _run_all(configs: list[FlightConfig], jobs: int, quiet: bool) -> list[FlightResult]:
    """Every config flown on ``jobs`` processes of the campaign engine's pool; results in the configs' order."""
    progress = Progress("flights", quiet=quiet)
    try:
        # lost=give_up (the default): a flight whose worker died twice leaves no report to write.
        return execute_in_order(configs, run_flight, jobs=jobs, on_progress=progress)
    finally:
        progress.close()


def _cell(result: FlightResult) -> str:
    if result.outcome is Outcome.DIVERGED:
        return f"diverged at {result.diverged_at:.2f} s"
    return " / ".join(f"{v:.4f}" for v in rmse(result))


def _change(ours_pd: float, ours_fuzzy: float) -> str:
    return f"{100.0 * (ours_fuzzy - ours_pd) / ours_pd:+.1f}"


def table10(results: dict[tuple[Critic, bool], FlightResult]) -> str:
    """Table 10 with the paper's values and this project's, and the relative change rows."""
    ours = {key: rmse(result) for key, result in results.items()}
    rows = []
    for critic in (Critic.PD, Critic.FUZZY):
        paper = PAPER_RMSE_M[(critic.value, False)] + PAPER_RMSE_M[(critic.value, True)]
        mine = tuple(ours[(critic, False)]) + tuple(ours[(critic, True)])
        rows += [[critic.value, "paper", *(f"{v:.4f}" for v in paper)],
                 [critic.value, "ours", *(f"{v:.4f}" for v in mine)],
                 [critic.value, "ours / paper", *(f"{m / p:.2f}" for m, p in zip(mine, paper))]]
    rows.append(["change (%)", "paper", *(f"{v:+.2f}" for v in PAPER_CHANGE_PERCENT)])
    rows.append(["change (%)", "ours", *(_change(ours[(Critic.PD, d)][i], ours[(Critic.FUZZY, d)][i])
                                         for d in (False, True) for i in range(3))])
    return "\n".join(table(["critic", "", "nominal x", "nominal y", "nominal z", "disturbed x", "disturbed y",
                             "disturbed z"], rows))


def _shown(value: object) -> str:
    """An option's value for a table: enum values by name, dataclasses as their fields."""
    if hasattr(value, "value") and not isinstance(value, (int, float)):
        return str(value.value)  # type: ignore[attr-defined]
    if hasattr(value, "__dataclass_fields__"):
        return ", ".join(f"{f.name}={_shown(getattr(value, f.name))}" for f in fields(value))  # type: ignore[arg-type]
    if value is None:
        return "default"
    return str(value)


def _assumptions(options: CascadeOptions, config: FlightConfig) -> str:
    """Every setting of the flight, generated from the configuration tree (docs/configuration.md)."""
    from sims.config.docs import assumptions_table

    settings = assumptions_table(config)
    noise = WhiteNoiseRollMoment()  # the disturbed cases' m_x (``_case``); ``config`` is the nominal one
    return (settings + f"\n\nThe disturbance m_x is Gaussian, std {noise.std:g} N m held per {noise.sample_time:g} s "
            f"(Simulink noise power {noise.power:.3g}), seed {config.seed}; the physics step is RK4.")


def _figures(results: dict[tuple[Critic, bool], FlightResult], out: Path, config: FlightConfig) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = []
    nominal = {c: results[(c, False)] for c in (Critic.PD, Critic.FUZZY)}
    colours = {Critic.PD: "tab:orange", Critic.FUZZY: "tab:blue"}

    fig = plt.figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d")
    times = np.linspace(0.0, config.duration, 801)
    ref = config.trajectory.positions(times)
    ax.plot(*ref.T, "k--", lw=1, label="desired (Eq. 20)")
    for critic, result in nominal.items():
        ax.plot(*result.position.T, color=colours[critic], lw=1, label=f"ACNFC, {critic.value} critic")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title("Fig. 14 style: desired and flown spiral")
    names.append(_save(fig, out / "fig14-trajectory.png"))

    for i, axis in enumerate("xyz"):
        fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
        first = next(iter(nominal.values()))
        top.plot(first.time, first.reference_position[:, i], "k--", lw=1, label="desired")
        for critic, result in nominal.items():
            top.plot(result.time, result.position[:, i], color=colours[critic], lw=1, label=critic.value)
            bottom.plot(result.time, result.position_error[:, i], color=colours[critic], lw=1, label=critic.value)
        top.set_ylabel(f"{axis} (m)")
        bottom.set_ylabel(f"error {axis} (m)")
        bottom.set_xlabel("t (s)")
        top.legend(fontsize=8)
        top.set_title(f"Fig. {15 + i} style: {axis} tracking with PD and fuzzy critics (nominal)")
        names.append(_save(fig, out / f"fig{15 + i}-{axis}-tracking.png"))

    disturbed = results[(Critic.FUZZY, True)]
    fig, ax = plt.subplots(figsize=(7, 2.8))
    ax.plot(disturbed.time, disturbed.disturbance_torque[:, 0] * 1e3, lw=0.6, color="tab:red")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("m_x (mN m)")
    ax.set_title("Fig. 18 style: the white-noise roll moment")
    names.append(_save(fig, out / "fig18-disturbance.png"))

    fuzzy = {"nominal": results[(Critic.FUZZY, False)], "disturbed": disturbed}
    for i, axis in enumerate("xyz"):
        fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
        top.plot(disturbed.time, disturbed.reference_position[:, i], "k--", lw=1, label="desired")
        for (label, result), colour in zip(fuzzy.items(), ("tab:blue", "tab:red")):
            top.plot(result.time, result.position[:, i], color=colour, lw=1, label=label)
            bottom.plot(result.time, result.position_error[:, i], color=colour, lw=1, label=label)
        top.set_ylabel(f"{axis} (m)")
        bottom.set_ylabel(f"error {axis} (m)")
        bottom.set_xlabel("t (s)")
        top.legend(fontsize=8)
        top.set_title(f"Fig. {19 + i} style: {axis}, fuzzy critics with and without disturbance")
        names.append(_save(fig, out / f"fig{19 + i}-{axis}-disturbance.png"))
    return names


def _save(fig, path: Path) -> str:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path.name


def _controller_table(results: dict[tuple[str, bool], FlightResult]) -> str:
    """Every controller, nominal and disturbed; RMSE also relative to the geometric controller's, the
    accuracy reference (README: which controllers use the reference's feed-forward)."""
    rows = []
    for (name, disturbed), result in results.items():
        data = summary(result)
        err = data["max_abs_error_m"]
        reference = results.get(("geometric", disturbed))
        relative = "–"
        if reference is not None and result.outcome is Outcome.COMPLETED:
            relative = " / ".join(f"{v:.2f}" for v in rmse(result) / rmse(reference))
        rows.append([name, "disturbed" if disturbed else "nominal", data["status"], _cell(result), relative,
                     f"{err['x']:.3f} / {err['y']:.3f} / {err['z']:.3f}", f"{data['rotor_saturation_time_s']:.2f}",
                     f"{result.timing.get('controller_us_per_step', float('nan')):.0f}"
                     f"{'*' if result.timing.get('loop') == 'compiled' else ''}"])
    lines = table(["controller", "case", "status", "RMSE x / y / z (m)", "RMSE / geometric's",
                   "max error x / y / z (m)", "rotor saturation (s)", "controller µs/step"], rows)
    lines += ["", "\\* flown by the compiled flight loop (sims/flight/compiled.py): the figure is the fused kernel alone, "
              "without the Python call of `controller.step` that the other rows include."]
    return "\n".join(lines)


def _where_acnfc_stands(results: dict[tuple[str, bool], FlightResult]) -> str:
    """One measured sentence: the ACNFC's nominal RMSE against every baseline's."""
    ours = results[("acnfc-fuzzy", False)]
    if ours.outcome is not Outcome.COMPLETED:
        return "The fuzzy-critic ACNFC did not complete the nominal spiral."
    mine = rmse(ours)
    others = {name: rmse(r) for (name, disturbed), r in results.items()
              if not disturbed and not name.startswith("acnfc") and r.outcome is Outcome.COMPLETED}
    worse = {axis: [n for n, v in others.items() if mine[i] > v[i]] for i, axis in enumerate("xyz")}
    parts = [f"in {axis} it is behind {', '.join(names)}" if names else f"in {axis} it is ahead of every baseline"
             for axis, names in worse.items()]
    return ("Where the ACNFC stands (fuzzy critics, nominal): " + "; ".join(parts) + ". Every controller's y "
            "RMSE is dominated by the start, 5.1 m/s behind the reference (docs/baselines.md).")


def reproduce(out: Path, *, sensitivity: bool = True, controllers: bool = True, figures: bool = True,
              jobs: int = 1, quiet: bool = False) -> dict[tuple[Critic, bool], FlightResult]:
    """Flies the four cases (and the sensitivity rows and baseline controllers unless switched off), writes
    the report and its figures into ``out`` (replacing only the files this command wrote there before, listed
    in its manifest, ``sims.output.policy``) and returns the four cases' results by (critic, disturbed). Raises
    ``KeyboardInterrupt`` before anything is written if interrupted while flying.
    """
    rows = [] if not sensitivity else sensitivity_rows()
    default = _row("default", "")
    configs = list(default.configs)
    for row in rows[1:]:
        configs.extend(row.configs)
    baselines = [Baseline(name) for name in BASELINES] if controllers else []  # one per law, at its shipped design
    controller_configs = [FlightConfig(trajectory=Spiral(), controller=BaselineController(baseline),
                                       disturbance=disturbance)
                          for baseline in baselines for disturbance in (None, WhiteNoiseRollMoment())]
    results = _run_all(configs + controller_configs, max(1, jobs), quiet)
    interrupts.check()  # a signal kept while the last flight ended: stop before writing anything
    main_results = {case: result for case, result in zip(CASES, results[:4])}
    row_results = [results[:4]] + [results[4 * i:4 * i + 4] for i in range(1, len(rows))]
    controller_results = {(c.controller.name, c.disturbance is not None): r
                          for c, r in zip(controller_configs, results[len(configs):])}
    for critic in (Critic.PD, Critic.FUZZY):
        controller_results[(f"acnfc-{critic.value}", False)] = main_results[(critic, False)]
        controller_results[(f"acnfc-{critic.value}", True)] = main_results[(critic, True)]

    # Only this command's files are replaced: the folder may hold a user's own (``--out .``).
    out.mkdir(parents=True, exist_ok=True)
    clear(REPRODUCE_OUTPUTS, out)
    drawn = [] if not figures else _figures(main_results, out, default.configs[0])
    report = _report(main_results, rows, row_results, controller_results if baselines else {}, drawn,
                     default.configs[0])
    (out / "report.md").write_text(report)
    record(REPRODUCE_OUTPUTS, out, ["report.md", *drawn])
    return main_results


#: Every file a report folder may hold from this command (the figures are ``_figures``' names): what
#: ``--overwrite`` removes in a folder written before the manifest was kept.
REPORT_FILES = ("report.md", "fig14-trajectory.png",
                *(f"fig{15 + i}-{axis}-tracking.png" for i, axis in enumerate("xyz")), "fig18-disturbance.png",
                *(f"fig{19 + i}-{axis}-disturbance.png" for i, axis in enumerate("xyz")))
#: What the reproduction writes into its folder (``sims.output.policy``): no ``--resume``, a report is one run.
REPRODUCE_OUTPUTS = CommandOutputs("sims.reproduce", "reproduction report", fixed=REPORT_FILES)


_START = {Start.REST: "at rest at the origin", Start.ON_REFERENCE: "on the reference with its velocity"}


def _report(main_results, rows, row_results, controller_results, figures, config: FlightConfig) -> str:
    options = config.controller.cascade
    ours = {key: rmse(r) for key, r in main_results.items()}
    completed = all(r.outcome is Outcome.COMPLETED for r in main_results.values())
    fuzzy_better = {d: [bool(ours[(Critic.FUZZY, d)][i] < ours[(Critic.PD, d)][i]) for i in range(2)]
                    for d in (False, True)}
    ratios = [ours[(c, d)][i] / PAPER_RMSE_M[(c.value, d)][i] for c, d in CASES for i in range(3)]
    worst = max(max(r, 1.0 / r) for r in ratios)
    out = [
        "# Reproduction of Tables 8-10",
        "",
        "Generated by `python -m sims.reproduce --overwrite` on the code in this repository; every number "
        "below is measured by that command (MuJoCo plant, 0.01 s control period, seed "
        f"{config.seed}, {config.duration:g} s spiral of Eq. 20, starting {_START[config.start]}).",
        "",
        "## 1. Table 10, side by side",
        "",
        table10(main_results),
        "",
        "Against the goals:",
        f"- both critics complete every case: **{'yes' if completed else 'no'}**",
        f"- fuzzy better than PD in x and y, nominal: **{'yes' if all(fuzzy_better[False]) else 'no'}** "
        f"(x {_change(ours[(Critic.PD, False)][0], ours[(Critic.FUZZY, False)][0])} %, "
        f"y {_change(ours[(Critic.PD, False)][1], ours[(Critic.FUZZY, False)][1])} %; paper −70.59 %, −39.78 %)",
        f"- fuzzy better than PD in x and y, disturbed: **{'yes' if all(fuzzy_better[True]) else 'no'}** "
        f"(x {_change(ours[(Critic.PD, True)][0], ours[(Critic.FUZZY, True)][0])} %, "
        f"y {_change(ours[(Critic.PD, True)][1], ours[(Critic.FUZZY, True)][1])} %; paper −72.01 %, −11.82 %)",
        f"- every RMSE within a factor 2 of the paper's: **{'yes' if worst <= 2.0 else 'no'}** "
        f"(worst factor {worst:.2f})",
        "",
        "## 2. Every assumption, with its value",
        "",
        "The paper leaves these open; each is a named switch (`acnfc/cascade.py`, `sims/config/tree.py`).",
        "",
        _assumptions(options, config),
        "",
    ]
    if rows:
        out += ["## 3. Sensitivity: one choice changed at a time",
                "",
                "Each cell is x / y / z RMSE in m (or when the flight diverged). Columns: the four cases.",
                "",
                *table(["switch", "change", "PD nominal", "fuzzy nominal", "PD disturbed", "fuzzy disturbed"],
                       ([row.name, row.change, *(_cell(r) for r in flown)] for row, flown in zip(rows, row_results))),
                ""]
    if controller_results:
        out += ["## 4. Every controller on the same plant",
                "",
                "Nominal and disturbed default spiral (seed 0), 40 s from rest. Controller µs/step is the wall "
                "time inside `controller.step` per 0.01 s period on the machine that ran the command (the "
                "first step, which loads compiled kernels, not counted); other flights run beside it, so "
                "take it as an order of magnitude. The geometric controller, with the reference's "
                "feed-forward, is the accuracy reference.",
                "",
                _controller_table(controller_results),
                "",
                _where_acnfc_stands(controller_results),
                ""]
    if figures:
        out += ["## 5. Figures in the style of the paper's Figs. 14-21", ""]
        out += [f"![{name}]({name})" for name in figures]
        out.append("")
    return "\n".join(out) + "\n"


