"""The quadrotor model: Table 1 parameters, Eq. 7 mixing, the analytic Eqs. 1-6, and the MJCF file."""

from models.analytic import (
    STATE_NAMES,
    air_drag,
    euler_rates,
    rotation_matrix,
    signed_rotor_speed_sum,
    state_derivative,
)
from models.mixing import ROTOR_SPIN_SIGNS, Mixer, MixResult, mixing_matrix
from models.params import QuadrotorParams, rpm_to_rad_s
from models.state import State, euler_from_quat_wxyz, quat_wxyz_from_euler

__all__ = [
    "MODEL_PATH",
    "ROTOR_SPIN_SIGNS",
    "STATE_NAMES",
    "MixResult",
    "Mixer",
    "ModelLoadError",
    "QuadrotorParams",
    "State",
    "air_drag",
    "euler_from_quat_wxyz",
    "euler_rates",
    "load_model",
    "mixing_matrix",
    "quat_wxyz_from_euler",
    "rotation_matrix",
    "rpm_to_rad_s",
    "signed_rotor_speed_sum",
    "state_derivative",
]


def __getattr__(name: str):
    # The loader's home is the plant package (models.loader, with the plant that needs it); import it only
    # when asked, so that the controllers, which use models' parameters and state, never pull in MuJoCo.
    if name in ("MODEL_PATH", "ModelLoadError", "load_model"):
        from models import loader

        return getattr(loader, name)
    raise AttributeError(f"module 'models' has no attribute {name!r}")
