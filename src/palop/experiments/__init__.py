"""Experiments: the paper's protocol over many scenes x variants x seeds, locally or on a Ray cluster."""

from .protocol import Cell, ExperimentConfig, aggregate, load_config, plan_cells, run_cell, run_experiment

__all__ = ["Cell", "ExperimentConfig", "aggregate", "load_config", "plan_cells", "run_cell", "run_experiment"]
