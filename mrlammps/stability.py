"""Old import path of ``mrlammps.studies.stability`` (the package's layout: README "Layout")."""

import sys

from mrlammps.studies import stability as _module

sys.modules[__name__] = _module
