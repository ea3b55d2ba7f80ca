"""The layers stay apart: the controllers know nothing of MuJoCo, the plant nothing of the controllers."""

import subprocess
import sys


def _imported(statement: str) -> set[str]:
    code = f"import sys; {statement}; print(' '.join(sorted(sys.modules)))"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return set(done.stdout.split())


def test_the_controllers_import_neither_mujoco_nor_the_scenarios():
    modules = _imported("import acnfc, acnfc.cascade, acnfc.baselines.geometric, acnfc.baselines.pid")
    assert "mujoco" not in modules and "dm_control" not in modules
    assert not any(name == "sims" or name.startswith("sims.") for name in modules)


# What the plant may take from acnfc: the numba plumbing its callback shares with the controllers' kernels (the
# deferred decorators, acnfc/kernels/jit.py; the ahead-of-time module finder, acnfc/kernels/aot.py) and the package's lazy
# __init__ that importing them runs. No controller, critic or network.
_KERNEL_PLUMBING = {"acnfc", "acnfc.kernels", "acnfc.kernels.jit", "acnfc.kernels.aot"}


def test_the_plant_imports_no_controller():
    modules = _imported("import sims.plant; sims.plant.QuadrotorPlant; sims.plant.native.passive_callback()")
    assert "sims.plant.native" in modules
    assert {name for name in modules if name == "acnfc" or name.startswith("acnfc.")} <= _KERNEL_PLUMBING
