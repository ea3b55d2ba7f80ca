"""``python -m sims.reproduce``: the ``acnfc reproduce`` command (``sims.experiments.reproduce``)."""

if __name__ == "__main__":
    from sims.cli.main import run_command

    run_command("reproduce")
