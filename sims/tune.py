"""``python -m sims.tune``: the ``acnfc tune`` command (``sims.cli.tune``)."""

if __name__ == "__main__":
    from sims.cli.main import run_command

    run_command("tune")
