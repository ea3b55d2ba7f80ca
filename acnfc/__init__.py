"""ACNFC: adaptive critic-based neurofuzzy control with PD or fuzzy critics (paper section 2.2).

Maps (time, error, error derivative) to a control effort and learns online; knows nothing about
the plant beyond the sign of its Jacobian. Quick start:

    >>> import acnfc
    >>> ctrl = acnfc.make_controller(acnfc.Axis.Z, acnfc.Critic.FUZZY)
    >>> effort = ctrl.step(0.0, 0.1, 0.0)
    >>> ctrl.diagnostics.critic_signal > 0
    True
"""

import importlib
from typing import TYPE_CHECKING

# Each public name is imported from its home module on first use (PEP 562), not here: the kernels behind the
# controllers start numba (~0.3 s), and a command that only reads the option dataclasses (a --help) must
# not wait for it. ``from acnfc import X`` and ``acnfc.X`` work as before.
_HOMES = {
    "ACNFC": ("acnfc.controller", "ACNFC"),
    "ConsequentInit": ("acnfc.controller", "ConsequentInit"),
    "PDSeed": ("acnfc.controller", "PDSeed"),
    "StepDiagnostics": ("acnfc.controller", "StepDiagnostics"),
    "make_controller": ("acnfc.controller", "make_controller"),
    "make_critic": ("acnfc.controller", "make_critic"),
    "Aggregation": ("acnfc.critics", "Aggregation"),
    "Critic": ("acnfc.critics", "Critic"),
    "Defuzzification": ("acnfc.critics", "Defuzzification"),
    "FuzzyAnd": ("acnfc.critics", "FuzzyAnd"),
    "FuzzyCritic": ("acnfc.critics", "FuzzyCritic"),
    "FuzzyCriticTable": ("acnfc.critics", "FuzzyCriticTable"),
    "Implication": ("acnfc.critics", "Implication"),
    "MamdaniOptions": ("acnfc.critics", "MamdaniOptions"),
    "OutputUniverse": ("acnfc.critics", "OutputUniverse"),
    "PDCritic": ("acnfc.critics", "PDCritic"),
    "PDCriticGains": ("acnfc.critics", "PDCriticGains"),
    "LearningRateMode": ("acnfc.learning", "LearningRateMode"),
    "LearningRateSchedule": ("acnfc.learning", "LearningRateSchedule"),
    "UpdateOrder": ("acnfc.learning", "UpdateOrder"),
    "consequent_update": ("acnfc.learning", "consequent_update"),
    "rate_factor": ("acnfc.learning", "rate_factor"),
    "FuzzyPartition": ("acnfc.membership", "FuzzyPartition"),
    "InputPartitions": ("acnfc.membership", "InputPartitions"),
    "MembershipFunction": ("acnfc.membership", "MembershipFunction"),
    "MFKind": ("acnfc.membership", "MFKind"),
    "gaussian_mf": ("acnfc.membership", "gaussian_mf"),
    "sigmoid_mf": ("acnfc.membership", "sigmoid_mf"),
    "CRITIC_INPUTS": ("acnfc.tables", "CRITIC_INPUTS"),
    "CRITIC_OUTPUTS": ("acnfc.tables", "CRITIC_OUTPUTS"),
    "CRITIC_RULES": ("acnfc.tables", "CRITIC_RULES"),
    "FUZZY_CRITIC_TABLES": ("acnfc.tables", "FUZZY_CRITIC_TABLES"),
    "JACOBIAN_SIGNS": ("acnfc.tables", "JACOBIAN_SIGNS"),
    "LEARNING_RATES": ("acnfc.tables", "LEARNING_RATES"),
    "NETWORK_INPUTS": ("acnfc.tables", "NETWORK_INPUTS"),
    "PD_CRITIC_GAINS": ("acnfc.tables", "PD_CRITIC_GAINS"),
    "Axis": ("acnfc.tables", "Axis"),
    "TSKNetwork": ("acnfc.tsk", "TSKNetwork"),
    "KERNELS_COMPILED": ("acnfc.kernels.fastpath", "COMPILED"),
}

if TYPE_CHECKING:
    from acnfc.controller import ACNFC, ConsequentInit, PDSeed, StepDiagnostics, make_controller, make_critic
    from acnfc.critics import (
        Aggregation, Critic, Defuzzification, FuzzyAnd, FuzzyCritic, FuzzyCriticTable, Implication,
        MamdaniOptions, OutputUniverse, PDCritic, PDCriticGains,
    )
    from acnfc.learning import LearningRateMode, LearningRateSchedule, UpdateOrder, consequent_update, rate_factor
    from acnfc.membership import (
        FuzzyPartition, InputPartitions, MembershipFunction, MFKind, gaussian_mf, sigmoid_mf,
    )
    from acnfc.tables import (
        CRITIC_INPUTS, CRITIC_OUTPUTS, CRITIC_RULES, FUZZY_CRITIC_TABLES, JACOBIAN_SIGNS, LEARNING_RATES,
        NETWORK_INPUTS, PD_CRITIC_GAINS, Axis,
    )
    from acnfc.tsk import TSKNetwork
    from acnfc.kernels.fastpath import COMPILED as KERNELS_COMPILED

__all__ = [
    "ACNFC",
    "Aggregation",
    "Axis",
    "CRITIC_INPUTS",
    "CRITIC_OUTPUTS",
    "CRITIC_RULES",
    "ConsequentInit",
    "Critic",
    "Defuzzification",
    "FUZZY_CRITIC_TABLES",
    "FuzzyAnd",
    "FuzzyCritic",
    "FuzzyCriticTable",
    "FuzzyPartition",
    "Implication",
    "InputPartitions",
    "JACOBIAN_SIGNS",
    "KERNELS_COMPILED",
    "LEARNING_RATES",
    "LearningRateMode",
    "LearningRateSchedule",
    "MFKind",
    "MamdaniOptions",
    "MembershipFunction",
    "NETWORK_INPUTS",
    "OutputUniverse",
    "PDCritic",
    "PDCriticGains",
    "PDSeed",
    "PD_CRITIC_GAINS",
    "StepDiagnostics",
    "TSKNetwork",
    "UpdateOrder",
    "consequent_update",
    "gaussian_mf",
    "make_controller",
    "make_critic",
    "rate_factor",
    "sigmoid_mf",
]


def __getattr__(name: str):
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module 'acnfc' has no attribute {name!r}")
    module, attribute = home
    value = getattr(importlib.import_module(module), attribute)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(list(globals()) + __all__)
