"""The agent: Algorithm 1 in parts (knowledge, navigation, executor, loop) and its run directories."""

from ..config import AgentConfig
from .executor import Executor, OutOfBudget
from .knowledge import Knowledge
from .loop import Agent, RecordingTrainer, Trainer
from .navigation import Navigator
from .run import RunExistsError, load_pairs, resume_run, run_agent, trace_summary

__all__ = [
    "Agent",
    "AgentConfig",
    "Executor",
    "Knowledge",
    "Navigator",
    "OutOfBudget",
    "RecordingTrainer",
    "Trainer",
    "run_agent",
    "resume_run",
    "trace_summary",
    "RunExistsError",
    "load_pairs",
]
