"""Closed-loop simulation: the chair chasing balls on a simulated court."""

from courtnav.sim.chase import (
    ChaseConfig,
    ChaseResult,
    Launch,
    choose_intercept,
    run_chase,
    sample_launches,
)

__all__ = [
    "ChaseConfig",
    "ChaseResult",
    "Launch",
    "choose_intercept",
    "run_chase",
    "sample_launches",
]
