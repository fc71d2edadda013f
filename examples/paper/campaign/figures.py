"""The campaign's summary figures that span several sweeps (issue 10), from their results.csv:

    python examples/paper/campaign/figures.py models  OUT.png --large DIR --variants DIR [DIR ...]
    python examples/paper/campaign/figures.py split   OUT.png --large DIR --medium DIR [DIR ...]
    python examples/paper/campaign/figures.py optimum OUT.png --rate-phi DIR
    python examples/paper/campaign/figures.py strain  OUT.png --large DIR --long DIR

Every point is the mean over seeds with its between-seed standard error; every panel is one
field (never averaged over fields) and every figure states its fixed conditions.
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import textwrap
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from mrlammps.record.results import window_drifts  # noqa: E402

_spec = importlib.util.spec_from_file_location("claims", Path(__file__).resolve().parent.parent / "claims.py")
claims = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(claims)
MU, H, Y = claims.MU, claims.H, claims.Y
COMMON = "N = 2000, d = 300 nm, Ms = 200 kA/m, Froehlich-Kennelly chi0 = 10.5"
ERRORS = "error bars: between-seed standard errors"


def _curve(ax, table: pd.DataFrame, y: str = Y, **style) -> None:
    m = claims.seed_means(table, [MU], y).sort_values(MU)
    label = style.pop("label", "")
    lo, hi = int(m["n"].min()), int(m["n"].max())
    seeds = f"{lo}-{hi} seeds" if hi != lo else seeds_text(lo)
    ax.errorbar(m[MU], m["mean"], yerr=m["sem"], marker="o", capsize=3, label=f"{label} ({seeds})", **style)


def _panels(fields, width: float = 5.5):
    fig, axes = plt.subplots(1, len(fields), figsize=(width * len(fields), 4.3), squeeze=False)
    return fig, list(axes[0])


def _finish(fig, out: str, caption: str) -> None:
    # wrapped to the figure's width (about 16 characters of 7-point text per inch)
    fig.text(0.01, 0.01, textwrap.fill(caption, int(fig.get_figwidth() * 16)), fontsize=7, va="bottom")
    fig.tight_layout(rect=(0, 0.09, 1, 1))
    fig.savefig(out, dpi=150)
    print(out)


def models(args) -> None:
    """The default model and each variant against mu, one panel per field, log stress."""
    large, variants = claims.load_all(args.large), claims.by_variant(claims.load_all(args.variants))
    fields = sorted({h for t in variants.values() for h in t[H].unique()})
    fig, axes = _panels(fields)
    for ax, h in zip(axes, fields):
        _curve(ax, large[large[H] == h], label="default model (rotation overdamped)")
        for name, t in variants.items():
            if (t[H] == h).any():
                _curve(ax, t[t[H] == h], label=name)
        ax.set(yscale="log", xlabel="friction coefficient mu", ylabel="tau_plate (Pa)", title=f"H = {h:g} kA/m")
        ax.legend(fontsize=7)
    _finish(fig, args.out, f"{COMMON}, phi = 0.10, 100 1/s, strain 5, averaged over 25-50 ms; {ERRORS}")


SPLIT = (("tau_plate_total_Pa", "total", "k"), ("tau_plate_magnetic_Pa", "magnetic", "C0"),
         ("tau_plate_normal_Pa", "normal contact", "C1"), ("tau_plate_tangential_Pa", "tangential (friction)", "C2"),
         ("tau_plate_vdw_Pa", "van der Waals", "C3"))


def split(args) -> None:
    """The stress split by force type over medium friction (mu 0.2-0.5), one panel per field:
    the medium-friction sweeps with the large-friction sweep's mu = 0.27 and 0.5."""
    table = pd.concat([t for t in (claims.load_all(args.large), claims.load_all(args.medium)) if t is not None])
    table = table[table[MU] <= 0.5 + 1e-9]
    fields = sorted(table[H].unique())
    fig, axes = _panels(fields)
    for ax, h in zip(axes, fields):
        for y, label, colour in SPLIT:
            if y in table.columns:
                _curve(ax, table[table[H] == h], y, label=label, color=colour)
        ax.axhline(0, color="0.6", lw=0.8)
        ax.set(xlabel="friction coefficient mu", ylabel="contribution to tau_plate (Pa)", title=f"H = {h:g} kA/m")
        ax.legend(fontsize=7)
    _finish(fig, args.out, f"{COMMON}, phi = 0.10, 100 1/s, strain 5, averaged over 25-50 ms; "
                           f"mu 0.27 and 0.5 from the large-friction sweep; {ERRORS}")


def optimum(args) -> tuple[str, list[tuple[str, str, float]]]:
    """Claims 7 and 8: stress against mu at 60 and 100 1/s (10 %), and at 10 and 20 % (100 1/s),
    each curve also relative to its own mean (the place of an optimum does not need the scale).
    A point holding a run whose averaging window drifts is drawn open. Returns the caption and
    the drifting points (claim, curve, mu)."""
    by_rate, by_phi = claims.split_rate_phi(claims.load(args.rate_phi))
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5))
    drifting: list[tuple[str, str, float]] = []
    for col, (table, by, fmt, claim, title) in enumerate((
            (by_rate, "shear.rate_per_s", "{:g} 1/s, phi 0.10", "claim 7", "claim 7: 60 vs 100 1/s at phi = 0.10"),
            (by_phi, "system.volume_fraction", "phi {:g}, 100 1/s", "claim 8", "claim 8: phi = 0.10 vs 0.20 at 100 1/s"))):
        for value, g in table.groupby(by):
            m = claims.seed_means(g, [MU]).sort_values(MU)
            label = legend_label(fmt, value, int(m["n"].min()))
            drifts = [mu for mu in m[MU] if _drifts(g[np.isclose(g[MU], mu)])]
            drifting.extend((claim, fmt.format(value), float(mu)) for mu in drifts)
            scale = m["mean"].mean()
            for ax, k in ((axes[0, col], 1.0), (axes[1, col], scale)):
                drawn = ax.errorbar(m[MU], m["mean"] / k, yerr=m["sem"] / k, marker="o", capsize=3, label=label)
                open_ = m[m[MU].isin(drifts)]
                if len(open_):  # an explicit colour: the curves' colour cycle is not advanced
                    colour = drawn.lines[0].get_color()
                    ax.plot(open_[MU], open_["mean"] / k, "o", ls="none", color=colour, mfc="white", mec=colour,
                            zorder=3)
        axes[0, col].set(ylabel="tau_plate (Pa)", title=title)
        axes[1, col].set(xlabel="friction coefficient mu", ylabel="tau_plate / its mean over mu")
        for ax in axes[:, col]:
            ax.axvspan(2.0, 2.75, color="0.9", zorder=0, label="the paper's optimum, 2-2.75" if ax is axes[0, col] else None)
            ax.legend(fontsize=7)
    seeds = pd.concat([by_rate, by_phi]).groupby([MU, "shear.rate_per_s", "system.volume_fraction"])["system.seed"]
    errors = ERRORS if seeds.nunique().min() > 1 else "one seed per point: no error bars (a between-seed error needs 2)"
    caption = (f"{conditions_of(pd.concat([by_rate, by_phi]))}, strain 5 (60 1/s: 83.3 ms), averaged over the second "
               f"half; {errors}")
    if drifting:
        caption += (f"; open markers ({len(drifting)}): a run in the point drifts over its averaging window (not a "
                    "steady state; its mean depends on the window)")
    _finish(fig, args.out, caption)
    plt.close(fig)
    return caption, drifting


def legend_label(fmt: str, value: float, seeds: int) -> str:
    """'100 1/s, phi 0.10 (3 seeds)', '(1 seed)' for one."""
    return fmt.format(value) + f" ({seeds_text(seeds)})"


def seeds_text(n: int) -> str:
    return f"{n} seed{'s' * (n != 1)}"


def _drifts(runs: pd.DataFrame) -> bool:
    """Whether a run of these was measured to drift over its averaging window (tau_plate)."""
    col = f"{Y}_stationary"
    return col in runs.columns and bool(window_drifts(runs[col]).any())


def conditions_of(table: pd.DataFrame) -> str:
    """The model and the fixed conditions of a loaded table, read from it (the literal preset's
    runs are not the default model's: a fixed caption named the wrong law). A condition that
    differs between the rows says so ("cap varies"), never one of its values."""
    def one(column: str):
        if column not in table.columns:
            return ABSENT
        values = {None if isinstance(v, float) and math.isnan(v) else v for v in table[column].tolist()}
        return values.pop() if len(values) == 1 else VARIES

    parts = [f"model {', '.join(sorted(table['model'].unique()))}"]
    for column, text in ((claims.N_PARTICLES, "N = {:g}"), ("material.diameter_m", "d = {:g} nm"),
                         (claims.MS, "Ms = {:g} kA/m"), (H, "H = {:g} kA/m")):
        value, scale = one(column), (1e-3 if column == claims.MS else 1e9 if column == "material.diameter_m" else 1)
        if value is VARIES:
            parts.append(text.split(" =")[0] + " varies")
        elif value is not ABSENT and value is not None:
            parts.append(text.format(value * scale))
    law, chi0 = one(claims.LAW), one(claims.CHI0)
    if law is VARIES:
        parts.append("the law varies")
    elif law not in (ABSENT, None):
        parts.append(f"{law} law" + (f" chi0 = {chi0:g}" if law == "frohlich-kennelly" and isinstance(chi0, float) else ""))
    rotation, cap, induction = one(claims.ROTATION), one(claims.CAP), one(claims.INDUCTION)
    if rotation is not ABSENT:
        parts.append("rotation varies" if rotation is VARIES else f"rotation {rotation}")
    if cap is not ABSENT:
        parts.append("the normal-force cap varies" if cap is VARIES
                     else "no normal-force cap" if cap is None else f"normal-force cap {cap:g}")
    if induction is not ABSENT:
        parts.append("mutual induction varies" if induction is VARIES else
                     "mutual induction" if str(induction).lower() in ("true", "1") else "no mutual induction")
    return ", ".join(parts)


ABSENT, VARIES = object(), object()


def strain(args) -> None:
    """The same conditions at strain 5 (window 25-50 ms) and strain 10 (window 50-100 ms)."""
    long = claims.load(args.long)
    h = float(long[H].iloc[0])
    large = claims.load_all(args.large)
    large = large[(large[H] == h) & large[MU].isin(long[MU].unique())]
    fig, ax = plt.subplots(figsize=(6.5, 4.3))
    for offset, (table, label) in enumerate(((large, "strain 5, averaged over 25-50 ms"),
                                             (long, "strain 10, averaged over 50-100 ms"))):
        m = claims.seed_means(table, [MU]).sort_values(MU)
        ax.errorbar(m[MU] + 0.03 * (offset - 0.5), m["mean"], yerr=m["sem"], marker="os"[offset], capsize=3, ls="none",
                    label=f"{label} ({seeds_text(int(m['n'].min()))})")
        for _, r in m.iterrows():
            ax.plot(np.full(len(r["values"]), r[MU] + 0.03 * (offset - 0.5)), r["values"],
                    "x", color=f"C{offset}", ms=4, alpha=0.6)
    ax.set(xlabel="friction coefficient mu", ylabel="tau_plate (Pa)", title=f"H = {h:g} kA/m: window length")
    ax.legend(fontsize=7)
    _finish(fig, args.out, f"{COMMON}, phi = 0.10, 100 1/s; x: single seeds; {ERRORS}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("figure", choices=("models", "split", "optimum", "strain"))
    ap.add_argument("out")
    for name in ("large", "medium", "variants"):
        ap.add_argument(f"--{name}", nargs="+")
    ap.add_argument("--rate-phi")
    ap.add_argument("--long")
    args = ap.parse_args()
    {"models": models, "split": split, "optimum": optimum, "strain": strain}[args.figure](args)


if __name__ == "__main__":
    main()
