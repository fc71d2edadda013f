"""Old import path of ``mrlammps.studies.converge`` (the package's layout: README "Layout")."""

import sys

from mrlammps.studies import converge as _module

sys.modules[__name__] = _module
