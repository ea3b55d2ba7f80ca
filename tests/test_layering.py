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


def test_the_plant_imports_no_controller():
    modules = _imported("import sims.plant; sims.plant.QuadrotorPlant")
    assert not any(name == "acnfc" or name.startswith("acnfc.") for name in modules)
