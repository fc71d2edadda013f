"""Old import path of ``mrlammps.analyses.structure`` (the package's layout: README "Layout")."""

import sys

from mrlammps.analyses import structure as _module

sys.modules[__name__] = _module
