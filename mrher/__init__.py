"""mrher: Model-based Relay Hindsight Experience Replay and its relatives, in PyTorch."""

__version__ = "0.1.0"
