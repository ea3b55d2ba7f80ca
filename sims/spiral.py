"""``python -m sims.spiral``: the ``acnfc spiral`` command (``sims.cli.spiral``)."""

if __name__ == "__main__":
    from sims.cli.main import run_command

    run_command("spiral")
