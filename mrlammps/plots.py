"""Old import path of ``mrlammps.analyses.plots`` (the package's layout: README "Layout")."""

import sys

from mrlammps.analyses import plots as _module

sys.modules[__name__] = _module
