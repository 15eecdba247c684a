"""Evaluation: ground-truth sets G[t,p], metrics, the paper's table, plots, the HTML report."""
