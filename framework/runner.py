"""Running a study: every method at every resolution, with outputs, summaries and figures.

Layout of a study's output folder::

    <out>/summary.json, summary.csv     one row per case (method, spacing, counts, cost, metrics)
    <out>/comparison.json               cross-resolution numbers per method and metric
    <out>/report.md, <out>/*.png        a table and the metrics' figures
    <out>/<method>/l0=<spacing>/        particles_*.vtu + particles.pvd (ParaView), series.csv,
                                        case.json (configuration, stages that ran, diagnosis)

A case that fails keeps its output so far and its diagnosis; the other cases go on.
"""
from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .components import CaseInfo, Metric
from .output import SnapshotWriter, atomic_write_text, write_json, write_summary
from .registry import Registry, default_registry
from .simulation import Method, Simulation
from .state import KIND_NAMES, State
from .study import MethodSpec, Study, load_study


def build_method(spec: MethodSpec, registry: Registry) -> Method:
    """Instantiate the components of a method spec."""
    return Method(spec.label, spec.kernel.create(registry), spec.operators.create(registry),
                  spec.free_surface.create(registry) if spec.free_surface is not None else None,
                  spec.pressure.create(registry), dict(spec.radii), spec.viscous_step)


def case_key(method: str, spacing: float) -> str:
    return f"{method}/l0={spacing:.6g}"


def _fields(state: State) -> dict[str, np.ndarray]:
    return {"velocity": state.u, "pressure": state.p, "viscosity": state.mu, "kind": state.kind,
            "free_surface": state.surface}


def _series_csv(series: dict[str, list[float]]) -> str:
    names = list(series)
    lines = [",".join(names)]
    for row in zip(*(series[n] for n in names)):
        lines.append(",".join(repr(float(v)) for v in row))
    return "\n".join(lines) + "\n"


@dataclass
class CaseOutcome:
    """A finished (or failed) case: its summary row, its metric series and its CaseInfo."""

    row: dict[str, Any]
    series: dict[str, np.ndarray]
    info: CaseInfo


def run_case(study: Study, method_label: str, spacing: float, out: Path, registry: Registry,
             progress: Callable[[float, float, int], None] | None = None) -> CaseOutcome:
    """Run one method at one spacing l0 (m) and write its outputs under ``out``."""
    spec = study.methods[method_label]
    folder = out / case_key(method_label, spacing)
    folder.mkdir(parents=True, exist_ok=True)
    scene = study.scene.create(registry).build(spacing)
    method = build_method(spec, registry)
    rheology = study.fluid.rheology.create(registry)
    metrics: list[Metric] = [m.create(registry) for m in study.metrics]
    writer = SnapshotWriter(folder)
    sim = Simulation(scene, density=study.fluid.density, rheology=rheology, method=method,
                     dt=study.time.dt, end=study.time.end, cfl=study.time.cfl,
                     sample_interval=study.time.samples, snapshot_times=study.time.snapshots,
                     sampler=lambda st: {k: v for m in metrics for k, v in m.sample(st, scene).items()},
                     writer=lambda t, st: writer.write(t, st.x, _fields(st)))
    counts = scene.counts()
    meta = {"case": case_key(method_label, spacing), "study": study.name, "method": method_label,
            "spacing": spacing, "dim": scene.dim, "stages": sim.stages, "status": "running",
            "components": {k: getattr(spec, k).label() for k in ("kernel", "operators", "pressure")}
            | {"free_surface": spec.free_surface.label() if spec.free_surface else None,
               "rheology": study.fluid.rheology.label(), "scene": study.scene.label()},
            "radii": spec.radii, "viscous_step": spec.viscous_step, "particles": counts}
    write_json(folder / "case.json", meta)
    result = sim.run(progress)
    series = {k: np.asarray(v) for k, v in result.series.items()}
    atomic_write_text(folder / "series.csv", _series_csv(result.series))
    info = CaseInfo(method_label, spacing, scene, study.fluid.density, study.time.end, study.base_dir, rheology)
    values: dict[str, Any] = {}
    for m in metrics:
        try:
            values.update(m.evaluate(series, info))
        except Exception as exc:  # a metric that cannot evaluate a failed run must not hide the run
            values[f"{m.name}_error"] = f"{type(exc).__name__}: {exc}"
    n_total = sum(counts.values())
    row = {"case": case_key(method_label, spacing), "method": method_label, "spacing": spacing,
           "particles": n_total, "fluid": counts["fluid"], "wall": counts["wall"], "dummy": counts["dummy"],
           "steps": result.steps, "wall_seconds": result.wall_seconds,
           "us_per_particle_step": 1e6 * result.wall_seconds / max(result.steps * n_total, 1),
           "status": result.status, "diagnosis": result.diagnosis,
           "mean_pressure_iterations": result.solver["mean_iterations"]} | values
    meta.update(status=result.status, diagnosis=result.diagnosis, steps=result.steps,
                wall_seconds=result.wall_seconds, stage_seconds=result.stage_seconds, solver=result.solver,
                metrics=values, snapshots=[[t, str(p.name)] for t, p in writer.files])
    write_json(folder / "case.json", meta)
    return CaseOutcome(row, series, info)


@dataclass
class StudyResult:
    """The rows of a study's summary, its cross-resolution comparison, and the files written."""

    rows: list[dict[str, Any]]
    comparison: dict[str, Any]
    out: Path
    figures: list[Path]

    @property
    def failed(self) -> list[dict[str, Any]]:
        return [r for r in self.rows if r["status"] != "finished"]


def run_study(study: Study | str | Path, out: str | Path | None = None, *, registry: Registry | None = None,
              quiet: bool = False) -> StudyResult:
    """Run every method of a study at every resolution (coarse to fine) and write the report."""
    registry = registry or default_registry()
    if not isinstance(study, Study):
        study = load_study(study, registry)
    out = Path(out).resolve() if out is not None else study.output
    out.mkdir(parents=True, exist_ok=True)
    spacings = sorted(study.resolutions, reverse=True)
    jobs = [(m, s) for m in study.methods for s in spacings]
    outcomes: list[CaseOutcome] = []
    from .progress import StudyProgress

    with StudyProgress(len(jobs), quiet=quiet) as bar:
        for method_label, spacing in jobs:
            task = bar.case(case_key(method_label, spacing), study.time.end)
            outcomes.append(run_case(study, method_label, spacing, out, registry, task.update))
            task.done(outcomes[-1].row)
            write_summary(out, [o.row for o in outcomes])
    rows = [o.row for o in outcomes]
    comparison = _compare(study, registry, outcomes)
    write_json(out / "comparison.json", comparison)
    figures = _plot(study, registry, outcomes, out)
    atomic_write_text(out / "report.md", _report(study, rows, comparison, figures, out))
    return StudyResult(rows, comparison, out, figures)


def _compare(study: Study, registry: Registry, outcomes: list[CaseOutcome]) -> dict[str, Any]:
    comparison: dict[str, Any] = {}
    for spec in study.metrics:
        metric = spec.create(registry)
        for method in study.methods:
            cases = [{"spacing": o.info.spacing, "series": o.series, "info": o.info} for o in outcomes
                     if o.info.method == method and o.row["status"] == "finished"]
            if len(cases) >= 2:
                comparison.setdefault(method, {}).update(metric.compare(cases))
    return comparison


def _plot(study: Study, registry: Registry, outcomes: list[CaseOutcome], out: Path) -> list[Path]:
    figures = []
    cases = [{"method": o.info.method, "spacing": o.info.spacing, "series": o.series, "info": o.info}
             for o in outcomes if len(o.series.get("t", ())) > 1]
    for spec in study.metrics:
        path = spec.create(registry).plot(cases, out / f"{spec.name}.png")
        if path is not None:
            figures.append(Path(path))
    return figures


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return "" if v is None else str(v)


def _report(study: Study, rows: list[dict], comparison: dict, figures: list[Path], out: Path) -> str:
    scalar_keys = [k for k in rows[0] if k not in ("case", "diagnosis") and all(
        isinstance(r.get(k), (int, float, str, type(None))) for r in rows)] if rows else []
    lines = [f"# {study.name}", "", study.description or "", "",
             f"Study file: `{study.path}`  ", f"Written {time.strftime('%Y-%m-%d %H:%M:%S')}", "",
             "| " + " | ".join(scalar_keys) + " |", "|" + "---|" * len(scalar_keys)]
    lines += ["| " + " | ".join(_fmt(r.get(k)) for k in scalar_keys) + " |" for r in rows]
    failed = [r for r in rows if r["status"] != "finished"]
    if failed:
        lines += ["", "## Failed cases", ""] + [f"- `{r['case']}`: {r['diagnosis']}" for r in failed]
    if comparison:
        lines += ["", "## Across resolutions", ""]
        for method, values in comparison.items():
            for k, v in values.items():
                lines.append(f"- {method}: `{k}` = {v if not isinstance(v, float) else f'{v:.4g}'}")
    for fig in figures:
        lines += ["", f"![{fig.stem}]({fig.relative_to(out)})"]
    return "\n".join(lines) + "\n"
