"""The agent: Algorithm 1 with perception, mapping, navigation and the executor of symbolic actions."""

from .agent import Agent, AgentConfig, OutOfBudget, RecordingTrainer
from .run import RunExistsError, resume_run, run_agent, trace_summary

__all__ = ["Agent", "AgentConfig", "OutOfBudget", "RecordingTrainer", "run_agent", "resume_run",
           "trace_summary", "RunExistsError"]
