"""``python -m sims.stress``: the ``acnfc stress`` command (``sims.cli.stress``)."""

if __name__ == "__main__":
    from sims.cli.main import run_command

    run_command("stress")
