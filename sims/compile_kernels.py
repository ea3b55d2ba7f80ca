"""``python -m sims.compile_kernels``: the ``acnfc build-kernels`` command (``sims.cli.build_kernels``)."""

if __name__ == "__main__":
    from sims.cli.main import run_command

    run_command("build-kernels")
