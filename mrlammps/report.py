"""Old import path of ``mrlammps.studies.report`` (the package's layout: README "Layout")."""

import sys

from mrlammps.studies import report as _module

sys.modules[__name__] = _module
