"""courtnav.policy: planners from a ball window and the chair's position to its next waypoints.

- :mod:`.base`: the interface (:class:`Policy`, :class:`PolicyConfig`), the kind registry,
  :func:`make_policy`, and :func:`load` for a saved policy of any kind.
- :mod:`.train`: the shared training loop (:class:`TrainConfig`, :func:`run_training`).
- :mod:`.fcr`, :mod:`.ae_fcr`, :mod:`.diffusion`, :mod:`.act`: the kinds. Each registers
  itself when imported, and :func:`policy_class` / :func:`load` import only the kind they
  need, so a kind whose dependencies are missing does not break the others.
"""

from courtnav.policy.base import (
    CONFIG_FILE,
    FORMAT,
    FORMAT_VERSION,
    KINDS,
    WEIGHTS_FILE,
    Batch,
    NoParams,
    Policy,
    PolicyConfig,
    TrainConfig,
    TrainLog,
    TrainProgress,
    available_kinds,
    load_policy,
    make_policy,
    policy_class,
    register,
)
from courtnav.policy.train import DEFAULT_STEPS, SCHEDULES, run_training

load = load_policy

__all__ = [
    "CONFIG_FILE",
    "DEFAULT_STEPS",
    "FORMAT",
    "FORMAT_VERSION",
    "KINDS",
    "SCHEDULES",
    "WEIGHTS_FILE",
    "Batch",
    "NoParams",
    "Policy",
    "PolicyConfig",
    "TrainConfig",
    "TrainLog",
    "TrainProgress",
    "available_kinds",
    "load",
    "load_policy",
    "make_policy",
    "policy_class",
    "register",
    "run_training",
]
