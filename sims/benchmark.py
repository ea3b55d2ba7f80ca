"""``python -m sims.benchmark``: the ``acnfc benchmark`` command (``sims.cli.benchmark``)."""

if __name__ == "__main__":
    from sims.cli.main import run_command

    run_command("benchmark")
