"""Real recorded data: where it lives, and (later) loaders for its formats."""

from servo.datasets.paths import DATA_ENV, DataNotFoundError, data_path, data_root

__all__ = ["DATA_ENV", "DataNotFoundError", "data_path", "data_root"]
