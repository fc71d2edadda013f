"""Old import path of ``mrlammps.analyses.snapshots`` (the package's layout: README "Layout")."""

import sys

from mrlammps.analyses import snapshots as _module

sys.modules[__name__] = _module
