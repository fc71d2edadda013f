"""Figures where people look rather than read (matplotlib, PNG, headless)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd


def _pyplot():
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    return plt


def _save(fig, out_png: str | Path) -> Path:
    import matplotlib.pyplot as plt  # noqa: PLC0415

    fig.tight_layout()
    out_png = Path(out_png)
    fig.savefig(out_png, dpi=120)
    plt.close(fig)
    return out_png


def plot_sweep(
    table: pd.DataFrame, x: str, out_png: str | Path, *, group: str | None = None, y: str = "tau_plate_total_Pa"
) -> Path:
    """y (with its standard error) against axis x, one line per value of ``group``.
    Replicate seeds are averaged: the wide-capped bar is the between-seed standard error
    of that average, the thick capless bar beside it the within-run error (one seed: only
    the within-run error)."""
    from mrlammps.sweep import replicate_means  # noqa: PLC0415

    for col in [x, y] + ([group] if group else []):
        if col not in table.columns:
            raise ValueError(f"no column {col!r} in the results; have: {', '.join(map(str, table.columns))}")
    done = table[table["status"] == "completed"]
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 4.2))
    groups = done.groupby(group) if group else [(None, done)]
    has_sem = f"{y}_sem" in done.columns  # structure_* columns come without error bars
    seeds = False
    for k, (value, g) in enumerate(groups):
        agg = replicate_means(g, [x], y).sort_values(x)
        seeds = seeds or bool((agg["n_seeds"] >= 2).any())
        between = agg["between_seed_sem"].where(agg["n_seeds"] >= 2, agg["within_run_sem"] if has_sem else 0.0)
        label = f"{group} = {value}" if group else None
        ax.errorbar(agg[x], agg["mean"], yerr=between, marker="o", capsize=4, color=f"C{k}", label=label)
        if has_sem and seeds:
            ax.errorbar(agg[x], agg["mean"], yerr=agg["within_run_sem"], fmt="none", elinewidth=3, alpha=0.5,
                        color=f"C{k}")
    ax.set_xlabel(x)
    ax.set_ylabel(y.replace("_Pa", " (Pa)"))
    ax.axhline(0, color="0.8", lw=0.8)
    if group:
        ax.legend()
    ax.set_title("mean over seeds ± between-seed standard error (thick: within-run error)" if seeds
                 else "mean ± standard error (integrated autocorrelation time)", fontsize=9)
    return _save(fig, out_png)


def plot_timeseries(
    run_dirs: list[str | Path], out_png: str | Path, *, column: str = "tau_plate_total_Pa", labels: list[str] | None = None
) -> Path:
    """Overlaid stress time series of several runs; the averaging window is shaded."""
    import json  # noqa: PLC0415

    from mrlammps.results import read_timeseries  # noqa: PLC0415

    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for k, run_dir in enumerate(run_dirs):
        ts = read_timeseries(run_dir)
        label = labels[k] if labels else str(run_dir)
        ax.plot(ts["time_s"] * 1e3, ts[column], lw=1, label=label)
        window = json.loads((Path(run_dir) / "summary.json").read_text()).get("averaging_window_s")
        if window and k == 0:
            ax.axvspan(window[0] * 1e3, window[1] * 1e3, color="0.93", zorder=0, label="averaging window")
    ax.set_xlabel("t (ms)")
    ax.set_ylabel(column.replace("_Pa", " (Pa)"))
    ax.legend(fontsize=8)
    return _save(fig, out_png)


def plot_split(run_dir: str | Path, out_png: str | Path, kind: str = "plate") -> Path:
    """One run's stress against time, split by contribution."""
    from mrlammps.results import read_timeseries  # noqa: PLC0415

    ts = read_timeseries(run_dir)
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for col in [c for c in ts.columns if c.startswith(f"tau_{kind}_")]:
        name = col.removeprefix(f"tau_{kind}_").removesuffix("_Pa")
        ax.plot(ts["time_s"] * 1e3, ts[col], lw=2 if name == "total" else 1, label=name)
    ax.set_xlabel("t (ms)")
    ax.set_ylabel(f"tau_{kind} (Pa)")
    ax.legend(fontsize=8)
    return _save(fig, out_png)


def plot_rdfs(run_dirs: list[str | Path], out_png: str | Path, labels: list[str] | None = None) -> Path:
    """Overlaid g(r) at the last time stored by `mrlammps analyze` in each run."""
    import json  # noqa: PLC0415

    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 4.2))
    for k, run_dir in enumerate(run_dirs):
        g = json.loads((Path(run_dir) / "structure_summary.json").read_text())["g_r"]
        last = [key for key in g if key != "r_d"][-1]
        ax.plot(g["r_d"], g[last], lw=1, label=f"{labels[k] if labels else run_dir} ({last})")
    ax.set_xlabel("r / d")
    ax.set_ylabel("g(r)")
    ax.legend(fontsize=8)
    return _save(fig, out_png)
