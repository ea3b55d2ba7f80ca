"""``python -m sims.config_docs``: the ``acnfc config-docs`` command (``sims.config.docs``)."""

if __name__ == "__main__":
    from sims.cli.main import run_command

    run_command("config-docs")
