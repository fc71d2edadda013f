"""Old import path of ``mrlammps.analyses.dumps`` (the package's layout: README "Layout")."""

import sys

from mrlammps.analyses import dumps as _module

sys.modules[__name__] = _module
