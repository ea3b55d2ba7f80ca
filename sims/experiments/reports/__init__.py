"""The measurement studies behind the results pages: each a ``python -m sims.experiments.reports.NAME`` command
on the experiment engine and the cell registry (robust: docs/robust.md; faults and stress_all: docs/stress.md;
rl: docs/rl.md; adaptive, controllers: docs/baselines.md). Speed measurements are in benchmarks/."""
