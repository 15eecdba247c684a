"""Environments: the interface, the registry, the checker; Gymnasium ids when gymnasium is installed."""

from importlib.util import find_spec

from .base import NAVIGATION, Binding, Environment, Observation, SimulatorEnv
from .checker import check_env
from .registry import ENVIRONMENTS, make, register, registered

__all__ = [
    "Environment",
    "Observation",
    "SimulatorEnv",
    "Binding",
    "NAVIGATION",
    "ENVIRONMENTS",
    "check_env",
    "make",
    "register",
    "registered",
]

if find_spec("gymnasium") is not None:  # palop/Household-v0 and palop/Grid-v0 ('gym' extra)
    from .gym import register_gym_envs

    register_gym_envs()
