#!/usr/bin/env bash
# From finished (or partly finished) campaign sweeps to examples/paper/results/: tables,
# figures and claims.csv. Usage: bash examples/paper/campaign/make_results.sh SWEEPS_DIR
# (SWEEPS_DIR holds large-friction/ and, where run, medium-friction/, fe3o4/).
set -euo pipefail
sweeps=${1:?usage: make_results.sh SWEEPS_DIR}
here=$(cd "$(dirname "$0")/.." && pwd)
out="$here/results"
mkdir -p "$out/figures"
lf="$sweeps/large-friction"
mrlammps analyze "$lf" >/dev/null
mrlammps results "$lf" > "$out/large_friction_results.txt" || true
cp "$lf/results.csv" "$out/large_friction_results.csv"
[ -f "$lf/optima.csv" ] && cp "$lf/optima.csv" "$out/large_friction_optima.csv"
for y in tau_plate_total_Pa tau_plate_magnetic_Pa tau_plate_normal_Pa tau_plate_tangential_Pa tau_paper_total_Pa \
         structure_mean_abs_dip_deg structure_frac_plate structure_frac_thick_chain structure_frac_chain \
         structure_thickness_d; do
    mrlammps plot "$lf" --x friction.mu --group field.H_kA_per_m --y "$y" -o "$out/figures/$y-vs-mu.png" >/dev/null
done
# Snapshots at the lowest and the highest friction (seed 1, each field run so far).
python - "$lf" "$out/figures" <<'PY'
import json, subprocess, sys
from pathlib import Path
sweep, figs = Path(sys.argv[1]), Path(sys.argv[2])
runs = []
for d in sorted((sweep / "runs").iterdir()):
    s = d / "scene.toml"
    if not (d / "summary.json").exists() or json.loads((d / "summary.json").read_text()).get("status") != "completed":
        continue
    import tomllib
    sc = tomllib.loads(s.read_text())
    runs.append((sc["field"]["H_kA_per_m"], sc["friction"]["mu"], sc["system"]["seed"], d))
for h in sorted({r[0] for r in runs}):
    mine = [r for r in runs if r[0] == h and r[2] == 1]
    for _, mu, _, d in (min(mine, key=lambda r: r[1]), max(mine, key=lambda r: r[1])) if mine else ():
        png = figs / f"snapshot_H{h:g}_mu{mu:g}_seed1.png"
        subprocess.run(["mrlammps", "snapshot", str(d), "--renderer", "matplotlib", "-o", str(png)], check=True,
                       stdout=subprocess.DEVNULL)
PY
args=(--large "$lf")
[ -d "$sweeps/medium-friction" ] && { mrlammps analyze "$sweeps/medium-friction" >/dev/null; args+=(--medium "$sweeps/medium-friction"); }
[ -d "$sweeps/fe3o4" ] && args+=(--fe3o4 "$sweeps/fe3o4")
python "$here/claims.py" "${args[@]}" -o "$out" --conditions "${CONDITIONS:-default model (rotation overdamped, accumulated spring, no rolling resistance), Froehlich-Kennelly chi0 = 10.5, strain 5, averaged over 25-50 ms}"
