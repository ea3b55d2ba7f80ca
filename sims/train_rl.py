"""``python -m sims.train_rl``: the ``acnfc train-rl`` command (``sims.experiments.train_rl``)."""

if __name__ == "__main__":
    from sims.cli.main import run_command

    run_command("train-rl")
