"""Old import path of ``dumps_toml``; the package's file writing is ``mrlammps.fileio``."""

from mrlammps.fileio import dumps_toml

__all__ = ["dumps_toml"]
