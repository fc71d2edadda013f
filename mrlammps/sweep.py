"""Old import path of ``mrlammps.studies.sweep`` (the package's layout: README "Layout")."""

import sys

from mrlammps.studies import sweep as _module

sys.modules[__name__] = _module
