"""mrlammps: particle simulations of magnetorheological fluids with LAMMPS (Pei et al. 2020)."""

__version__ = "0.1.0"
# Bumped whenever a change alters the physics a given scene produces (keys reusable runs).
PHYSICS_VERSION = 1
