"""Makes docs/images/fly-figure-eight.png: what `python -m sims.fly --trajectory figure-eight` flies.

    PYTHONPATH=. python docs/images/make_fly_figure.py

Top view and x, y against time of the default figure-eight (20 s, from rest, 2 s smooth start), flown by the
ACNFC with fuzzy critics (the command's default) and by the geometric baseline, beside the reference.
"""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from acnfc.baselines import Baseline  # noqa: E402
from sims.config.tree import ACNFCController, BaselineController, FlightConfig  # noqa: E402
from sims.flight.metrics import rmse  # noqa: E402
from sims.flight.run import reference_of, run_flight  # noqa: E402
from sims.trajectory import FigureEight, positions_of  # noqa: E402

OUT = Path(__file__).resolve().parent / "fly-figure-eight.png"


def main() -> None:
    base = FlightConfig(trajectory=FigureEight(), duration=20.0)
    flights = {"ACNFC, fuzzy critics": run_flight(base),
               "geometric": run_flight(base.replace(controller=BaselineController(Baseline.GEOMETRIC)))}
    times = np.linspace(0.0, base.duration, 2001)
    reference = positions_of(reference_of(base), times)
    fig, (top, series) = plt.subplots(1, 2, figsize=(11, 4.2), gridspec_kw={"width_ratios": [1.1, 1.6]})
    top.plot(reference[:, 0], reference[:, 1], color="0.6", lw=3, label="reference")
    colours = {"ACNFC, fuzzy critics": "tab:blue", "geometric": "tab:orange"}
    for name, result in flights.items():
        e = rmse(result)
        label = f"{name} (3-D RMSE {np.sqrt(np.sum(e**2)):.3f} m)"
        top.plot(result.position[:, 0], result.position[:, 1], color=colours[name], lw=1.2, label=label)
        series.plot(result.time, result.position[:, 0], color=colours[name], lw=1.2)
        series.plot(result.time, result.position[:, 1], color=colours[name], lw=1.2, ls="--")
    series.plot(times, reference[:, 0], color="0.6", lw=3, zorder=0)
    series.plot(times, reference[:, 1], color="0.6", lw=3, ls="--", zorder=0)
    top.set(xlabel="x (m)", ylabel="y (m)", title="figure-eight, top view", aspect="equal")
    top.legend(loc="upper center", bbox_to_anchor=(0.5, -0.18), fontsize=8)
    series.set(xlabel="t (s)", ylabel="m", title="x (solid) and y (dashed) against time; reference in grey")
    series.axvspan(0.0, 2.0, color="0.93", zorder=-1)
    series.text(1.0, series.get_ylim()[1] * 0.9, "smooth\nstart", ha="center", fontsize=8)
    fig.tight_layout()
    fig.savefig(OUT, dpi=110)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
