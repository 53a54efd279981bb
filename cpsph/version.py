"""The code version: part of every cache key and checkpoint (a change of the numerics bumps it)."""

__version__ = "0.7.0"
