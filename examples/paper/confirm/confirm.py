"""The confirmation of the literal preset at the paper's size (issue #22 item 4): one row per
field H from sweeps of literal_171.toml and literal_34.toml, with the screen's verdicts
(screen.py: the interior maximum against twice the between-seed error, TOST flatness, the
optimum's position with its bootstrap interval), and one figure against the default model's
campaign at the same N (results/large_friction_results.csv).

    python examples/paper/confirm/confirm.py examples/paper/results/confirm_results.csv \
        sweeps/confirm sweeps/confirm-34 -o examples/paper/results

Each source is a sweep directory or an earlier confirm_results.csv (a chunk's committed table:
a new machine has no run directories); a later source's run replaces the same run (its key).
A row with fewer than 2 seeds at some mu, or fewer than 3 mu, has no verdict (it says so).
"""

from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

HERE = Path(__file__).resolve().parent
_spec = importlib.util.spec_from_file_location("screen", HERE.parent / "screen" / "screen.py")
screen = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(screen)

H = "field.H_kA_per_m"
DEFAULT_CAMPAIGN = HERE.parent / "results" / "large_friction_results.csv"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sources", nargs="+")
    ap.add_argument("-o", "--output", default="examples/paper/results")
    args = ap.parse_args()
    table = screen.runs_table(args.sources)
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    table.to_csv(out / "confirm_results.csv", index=False)
    rows = []
    for field, g in table.groupby(H):
        r = screen.screen_rows(g)
        r.insert(0, H, field)
        rows.append(r)
    rows = pd.concat(rows, ignore_index=True)
    rows.to_csv(out / "confirm.csv", index=False)
    figure(table, out / "figures" / "confirm.png")
    shown = [c for c in (H, "combination", "runs", "seeds", "optimum", "tau_plate_Pa_by_mu", "size", "x", "x_lo",
                         "x_hi", "rise_from_lowest", "flat_within_5pct", "cap_fraction_largest_mu") if c in rows.columns]
    print(rows[shown].to_string(index=False, float_format=lambda v: f"{v:.3g}"))


def figure(table: pd.DataFrame, png: Path) -> Path:
    """tau_plate against mu per field: the literal preset's seed means with between-seed
    errors (single seeds as points), the default model's campaign beside it."""
    png.parent.mkdir(parents=True, exist_ok=True)
    done = table[table["status"] == "completed"]
    fields = sorted(done[H].unique())
    fig, axes = plt.subplots(1, len(fields), figsize=(5.5 * len(fields), 4.4), squeeze=False)
    default = pd.read_csv(DEFAULT_CAMPAIGN) if DEFAULT_CAMPAIGN.is_file() else None
    for ax, field in zip(axes[0], fields):
        g = done[done[H] == field]
        stats = g.groupby(screen.MU)["tau_plate_total_Pa"].agg(["mean", "sem", "count"]).reset_index()
        ax.errorbar(stats[screen.MU], stats["mean"], yerr=stats["sem"].fillna(0), fmt="-o", capsize=3,
                    label="literal preset (mean ± between-seed s.e.; seeds per mu: "
                          + ",".join(str(int(c)) for c in stats["count"]) + ")")
        if default is not None:
            d = default[(default[H] == field) & (default["status"] == "completed")]
            ds = d.groupby(screen.MU)["tau_plate_total_Pa"].agg(["mean", "sem"]).reset_index()
            ax.errorbar(ds[screen.MU], ds["mean"], yerr=ds["sem"], fmt="--s", capsize=3, color="0.4",
                        label="default model (campaign, 3 seeds)")
        ax.set_title(f"H = {field:g} kA/m", fontsize=10)
        ax.set_xlabel("friction coefficient mu")
        ax.set_ylabel("plate shear stress tau_plate (Pa)")
        ax.legend(fontsize=7)
    fig.text(0.01, 0.01, "N = 2000, phi = 0.1, 100 1/s, 50 ms (strain 5), averaged over 25-50 ms; literal preset: "
             "rotation none, cap 10, capped k_t, mutual induction, Langevin law; default: campaign (Froehlich-Kennelly "
             "chi0 = 10.5)", fontsize=7)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    fig.savefig(png, dpi=120)
    plt.close(fig)
    return png


if __name__ == "__main__":
    main()
