"""Learning: datasets T[t,p] on disk (crash-safe), classifiers, training, inference."""

from .datasets import Dataset, Sample

__all__ = ["Dataset", "Sample"]
