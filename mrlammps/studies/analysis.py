"""The one loop that analyses every run of a sweep: the microstructure of each completed run
with a dump (analyses.structure.StructureAnalysis, recorded in its summary), resumable like
the runs themselves (a run analysed since its dump was written is kept unless ``redo``), then
the results table with its structure columns."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from mrlammps.analyses.structure import StructureAnalysis
from mrlammps.record.run_record import RunRecord
from mrlammps.studies.manifest import RUNS
from mrlammps.studies.table import run_status, write_results


@dataclass(frozen=True)
class SweepAnalysis:
    analysed: int  # runs analysed now
    kept: int  # runs already analysed from their present dump
    notes: tuple[str, ...] = ()  # one line per run whose dump was cut short (its whole frames analysed)


def analyze_sweep(sweep_dir: str | Path, *, redo: bool = False, verbose: bool = False) -> SweepAnalysis:
    """Analyse every completed run of ``sweep_dir`` that has a dump and no current analysis
    (``redo``: every one again), then rewrite the results table."""
    sweep_dir = Path(sweep_dir)
    analysed = kept = 0
    notes: list[str] = []
    runs = sweep_dir / RUNS
    for run_dir in sorted(runs.iterdir()) if runs.is_dir() else []:
        if run_status(run_dir) != "completed":
            continue
        record = RunRecord.load(run_dir)
        if not record.has_dump:
            continue
        if not redo and record.structure_is_current():
            kept += 1
            continue
        analysis = StructureAnalysis(run_dir)
        analysis.run(verbose=verbose).record()
        analysed += 1
        if analysis.dump_note:
            notes.append(analysis.dump_note)
        if analysis.g_r_note:
            notes.append(f"{run_dir.name}: {analysis.g_r_note}")
    write_results(sweep_dir)
    return SweepAnalysis(analysed=analysed, kept=kept, notes=tuple(notes))
