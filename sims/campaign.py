"""``python -m sims.campaign``: the ``acnfc campaign`` command (``sims.cli.campaign``)."""

if __name__ == "__main__":
    from sims.cli.main import run_command

    run_command("campaign")
