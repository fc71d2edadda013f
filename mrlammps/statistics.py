"""Old import path of ``mrlammps.record.statistics`` (the package's layout: README "Layout")."""

import sys

from mrlammps.record import statistics as _module

sys.modules[__name__] = _module
