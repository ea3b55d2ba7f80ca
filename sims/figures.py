"""``python -m sims.figures``: the ``acnfc figures`` command (``sims.cli.figures``)."""

if __name__ == "__main__":
    from sims.cli.main import run_command

    run_command("figures")
