"""Old import path of ``mrlammps.studies.compare`` (the package's layout: README "Layout")."""

import sys

from mrlammps.studies import compare as _module

sys.modules[__name__] = _module
