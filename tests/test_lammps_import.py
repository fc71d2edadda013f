"""A user's own LAMMPS script in mrlammps's environment: plain `import lammps` must work
(the wheel's liblammps needs MPICH's libmpi.so.12, which nothing puts on the loader path;
mrlammps-lammps-mpi.pth + mrlammps/_mpi_hook.py preload it on the first `import lammps`)."""

import os
import site
import subprocess
import sys
from pathlib import Path

import pytest

PTH = "mrlammps-lammps-mpi.pth"
SOURCE_PTH = Path(__file__).resolve().parents[1] / PTH
USER_SCRIPT = "import lammps; lammps.lammps(cmdargs=['-screen', 'none', '-log', 'none']).close(); print('lammps ok')"


def run(code: str) -> subprocess.CompletedProcess:
    # a user's shell: without the LD_LIBRARY_PATH that importing lammps.executable (the
    # wheel's lmp launcher, used by other tests) adds to this process's environment
    env = {k: v for k, v in os.environ.items() if k != "LD_LIBRARY_PATH"}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=env)


def installed_pth() -> Path | None:
    for d in site.getsitepackages():
        if (Path(d) / PTH).exists():
            return Path(d) / PTH
    return None


def test_plain_import_lammps_in_the_installed_environment():
    if installed_pth() is None:
        pytest.skip(f"{PTH} is not in site-packages: an editable install (pip install -e) does not ship it; "
                    "README 'Your own LAMMPS scripts' shows the one-line copy")
    out = run(USER_SCRIPT)
    assert out.returncode == 0 and "lammps ok" in out.stdout, out.stderr[-2000:]


def test_the_shipped_pth_is_what_makes_plain_import_work(tmp_path):
    if not SOURCE_PTH.exists():
        pytest.skip("not a source checkout")
    (tmp_path / PTH).write_text(SOURCE_PTH.read_text())
    # site.addsitedir processes a .pth exactly as interpreter start-up does for site-packages
    out = run(f"import site; site.addsitedir({str(tmp_path)!r}); {USER_SCRIPT}")
    assert out.returncode == 0 and "lammps ok" in out.stdout, out.stderr[-2000:]
    if installed_pth() is None:  # the control: without the hook the wheel's library is not found
        bare = run(USER_SCRIPT)
        assert bare.returncode != 0 and "libmpi.so.12" in bare.stderr
