"""palop: plan and act to learn object properties."""

__version__ = "0.1.0"
__all__ = ["__version__"]
