"""The config tree, named methods, and how a run's config is resolved from them.

:mod:`~palop.config.tree` holds every setting and its default once; :mod:`~palop.config.methods` the
shipped presets (``paper``, ``palop``); :mod:`~palop.config.load` reads TOML and ``--set`` values with
each error's key path and place.
"""

from . import load, methods, tree
from .load import *  # noqa: F403
from .methods import *  # noqa: F403
from .tree import *  # noqa: F403

__all__ = [*tree.__all__, *load.__all__, *methods.__all__]
