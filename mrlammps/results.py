"""Old import path of ``mrlammps.record.results`` (the package's layout: README "Layout")."""

import sys

from mrlammps.record import results as _module

sys.modules[__name__] = _module
