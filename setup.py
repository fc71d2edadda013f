"""Only what pyproject.toml cannot say: ship ``mrlammps-lammps-mpi.pth`` at the top of the
wheel, so that it lands in site-packages and a plain ``import lammps`` finds MPICH's
libmpi (mrlammps/_mpi_hook.py). Everything else is in pyproject.toml."""

from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

PTH = "mrlammps-lammps-mpi.pth"


class BuildPyWithPth(build_py):
    def run(self):
        super().run()
        self.copy_file(str(Path(__file__).parent / PTH), str(Path(self.build_lib) / PTH), preserve_mode=False)

    def get_outputs(self, include_bytecode=True):
        return [*super().get_outputs(include_bytecode), str(Path(self.build_lib) / PTH)]


setup(cmdclass={"build_py": BuildPyWithPth})
