"""``python -m sims.fly``: the ``acnfc fly`` command (``sims.cli.fly``)."""

if __name__ == "__main__":
    from sims.cli.main import run_command

    run_command("fly")
