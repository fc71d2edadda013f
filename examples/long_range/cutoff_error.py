"""What the dipole cut-off costs (issue #26 item 4): the magnetic shear stress and energy of
point dipoles on the last frames of finished runs, by Ewald summation (LAMMPS ewald/disp,
conducting boundaries) against the truncated sums the package runs (point dipoles cut at r_c
and LAMMPS's shifted force), with the time of one force evaluation of each.

    python examples/long_range/cutoff_error.py RUN_DIR [RUN_DIR ...] -o examples/long_range/results

Writes cutoff_error.csv (one row per frame x method x cut-off), cutoff_summary.csv (per run
model x method x cut-off: the mean error and its between-frame standard deviation, the time
against the Ewald sum and against the 4 d cut) and cutoff_error.png (the error against the
time, the conditions in the caption)."""

from __future__ import annotations

import argparse
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd

from mrlammps.analyses.long_range import EWALD_ACCURACY, EWALD_REAL_CUTOFF_D, cutoff_table
from mrlammps.analyses.plots import save_figure, subplots


def model_of(run_dir: Path) -> str:
    scene = tomllib.loads((run_dir / "scene.toml").read_text())
    k, f = scene["kinetics"], scene["field"]
    model = "literal" if k.get("rotation") == "none" and f.get("mutual_induction") else "default"
    return f"{model}, H {f['H_kA_per_m']:g} kA/m, mu {scene['friction']['mu']:g}, N {scene['system']['n_particles']}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("-o", "--output", type=Path, required=True)
    parser.add_argument("--frames", type=int, default=3)
    args = parser.parse_args()
    args.output.mkdir(parents=True, exist_ok=True)
    tables = []
    for run in args.runs:
        table = cutoff_table(run, frames=args.frames, cutoffs_d=(2.0, 3.0, 4.0, 6.0, 8.0, 10.0))
        table.insert(0, "run", model_of(run))
        tables.append(table)
        print(f"{run}: {len(table)} rows", flush=True)
    rows = pd.concat(tables, ignore_index=True)
    rows.to_csv(args.output / "cutoff_error.csv", index=False)
    cuts = rows[rows["method"] != "ewald"]
    summary = cuts.groupby(["run", "method", "cutoff_d"]).agg(
        frames=("step", "size"),
        net_transverse_moment=("net_transverse_moment", "mean"),
        longest_cutoff_d=("longest_cutoff_d", "min"),
        tau_xz_error_mean=("tau_xz_error_relative", "mean"), tau_xz_error_sd=("tau_xz_error_relative", "std"),
        tau_xz_vs_longest_mean=("tau_xz_vs_longest_cut_relative", "mean"),
        tau_xz_vs_longest_sd=("tau_xz_vs_longest_cut_relative", "std"),
        tau_plate_vs_longest_mean=("tau_plate_vs_longest_cut_relative", "mean"),
        tau_plate_vs_longest_sd=("tau_plate_vs_longest_cut_relative", "std"),
        energy_error_mean=("energy_error_relative", "mean"),
        time_vs_ewald=("time_vs_ewald", "median"), seconds_per_evaluation=("seconds_per_evaluation", "median"),
    ).reset_index()
    base = summary[(summary["method"] == "cut") & (summary["cutoff_d"] == 4.0)].set_index("run")["seconds_per_evaluation"]
    summary["time_vs_cut_4d"] = summary["seconds_per_evaluation"] / summary["run"].map(base)
    summary.to_csv(args.output / "cutoff_summary.csv", index=False)
    with pd.option_context("display.width", 200, "display.max_columns", 20):
        print(summary.round(4).to_string(index=False))
    fig, axes = subplots(1, 3, figsize=(15, 4.6))
    for (run, method), g in summary.groupby(["run", "method"]):
        style = "-o" if method == "cut" else "--s"
        for ax, y, sd in ((axes[0], "tau_xz_error_mean", "tau_xz_error_sd"),
                          (axes[1], "tau_xz_vs_longest_mean", "tau_xz_vs_longest_sd"),
                          (axes[2], "tau_plate_vs_longest_mean", "tau_plate_vs_longest_sd")):
            ax.errorbar(g["time_vs_cut_4d"], 100 * g[y], yerr=100 * g[sd], fmt=style, ms=4, capsize=2,
                        label=f"{method}: {run}")
            for _, r in g.iterrows():
                ax.annotate(f"{r['cutoff_d']:g}", (r["time_vs_cut_4d"], 100 * r[y]), fontsize=6,
                            textcoords="offset points", xytext=(3, 3))
    axes[0].set_ylabel("tau_xz (-W_xz) error against Ewald (%)")
    axes[1].set_ylabel("tau_xz (-W_xz) against the longest point cut (%)")
    axes[2].set_ylabel("tau_plate (-W_zx) against the longest point cut (%)")
    for ax in axes:
        ax.set_xscale("log")
        ax.axhline(0, color="0.5", lw=0.8)
        ax.set_xlabel("time of one magnetic force evaluation / that of the 4 d point cut")
    axes[0].legend(fontsize=6)
    caption = (f"point dipoles (no c_m) on the last {args.frames} dump frames of each run (N = 2000, 50 ms, strain 5); "
               f"labels: cut-off in d; the longest point cut: 10 d (8 d in a frame tilted past half the box's narrowest half-width); error bars: between-frame sd. Ewald: ewald/disp, real space {EWALD_REAL_CUTOFF_D:g} d, "
               f"accuracy {EWALD_ACCURACY:g}, conducting boundaries; one thread.")
    fig.text(0.01, 0.01, caption, fontsize=7, ha="left", va="bottom", wrap=True)
    save_figure(fig, args.output / "cutoff_error.png", caption_lines=2)
    print(f"wrote {args.output / 'cutoff_error.png'}")


if __name__ == "__main__":
    main()
