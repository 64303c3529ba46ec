"""Cost of classic MPS per particle-step, by stage, on the Martin & Moyce dam break.

Run: python studies/benchmarks/bench_dam_break.py [--steps 200] [--repeats 3] [--sizes 30 110]

For each resolution (a/l0 given by --sizes; 30 gives about 3,000 particles, 110 about 30,000,
fluid + wall + dummy) the case is advanced ``--warmup`` steps (compilation, start of the flow),
then ``--steps`` steps are timed ``--repeats`` times from the same state. Printed and written to
studies/benchmarks/results/dam_break.{md,json}: microseconds per particle-step (wall clock) per
stage and in total (medians over the repeats), pressure-solve iterations per step, neighbours per
particle at each radius, and the machine's core and thread counts.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

import numba
import numpy as np

from mpsph.registry import default_registry
from mpsph.simulation import Simulation
from mpsph.runner import build_method
from mpsph.study import load_study

HERE = Path(__file__).resolve().parent
STUDY = HERE.parent / "martin_moyce_1952.yaml"
STAGES = ("neighbours", "viscous", "predict", "free_surface", "pressure_assembly", "pressure_solve", "pressure")


def measure(study, registry, a_over_l0: int, warmup: int, steps: int, repeats: int) -> dict:
    a = study.scene.params.column_width
    spacing = a / a_over_l0
    scene = study.scene.create(registry).build(spacing)
    method = build_method(study.methods["classic_mps"], registry)
    sim = Simulation(scene, density=study.fluid.density, rheology=study.fluid.rheology.create(registry),
                     method=method, dt=study.time.dt, end=1.0)
    dt = min(study.time.dt, 0.2 * spacing / 2.0)  # the CFL cap of the study at the flow's ~2 m/s
    for _ in range(warmup):
        sim.step(dt)
    start_state = sim.state.copy()
    n = scene.x.shape[0]
    runs = []
    for _ in range(repeats):
        sim.state.x[:], sim.state.u[:], sim.state.p[:] = start_state.x, start_state.u, start_state.p
        sim.ctx.moved()
        sim.timer.totals.clear()
        iters = 0
        t0 = time.perf_counter()
        for _ in range(steps):
            iters += sim.step(dt).iterations
        total = time.perf_counter() - t0
        per = {k: 1e6 * v / (steps * n) for k, v in sim.timer.totals.items()}
        per["total"] = 1e6 * total / (steps * n)
        per["other"] = per["total"] - sum(v for k, v in per.items() if k != "total")
        runs.append((per, iters / steps))
    neighbours = {stage: float(np.mean(np.diff(sim.ctx.pairs(stage).indptr))) for stage in method.radii}
    keys = sorted({k for per, _ in runs for k in per}, key=lambda k: (STAGES + ("other", "total")).index(k)
                  if k in STAGES + ("other", "total") else 99)
    return {"a_over_l0": a_over_l0, "spacing_m": spacing, "particles": n, "counts": scene.counts(),
            "steps": steps, "repeats": repeats, "dt_s": dt,
            "us_per_particle_step": {k: statistics.median(per.get(k, 0.0) for per, _ in runs) for k in keys},
            "pressure_iterations_per_step": statistics.median(it for _, it in runs),
            "neighbours_per_particle": neighbours}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[30, 110], help="a/l0 of each case")
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--warmup", type=int, default=50)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", type=Path, default=HERE / "results")
    args = ap.parse_args()
    registry = default_registry()
    study = load_study(STUDY, registry)
    machine = {"cores": os.cpu_count(), "numba_threads": numba.get_num_threads(),
               "threading_layer": None, "python": platform.python_version(), "numba": numba.__version__}
    rows = []
    for size in args.sizes:
        rows.append(measure(study, registry, size, args.warmup, args.steps, args.repeats))
        machine["threading_layer"] = numba.threading_layer()
        r = rows[-1]
        print(f"a/l0 = {size}: {r['particles']} particles, {r['us_per_particle_step']['total']:.2f} us per "
              f"particle-step, {r['pressure_iterations_per_step']:.1f} CG iterations per step", flush=True)
    stages = list(rows[0]["us_per_particle_step"])
    lines = [f"# Classic MPS dam break, microseconds per particle-step (median of {args.repeats} runs)", "",
             f"Machine: {machine['cores']} cores, {machine['numba_threads']} numba threads "
             f"({machine['threading_layer']}), Python {machine['python']}, numba {machine['numba']}.", "",
             "| a/l0 | particles | " + " | ".join(stages) + " | CG it./step | neighbours (" +
             ", ".join(rows[0]["neighbours_per_particle"]) + ") |",
             "|" + "---|" * (len(stages) + 4)]
    for r in rows:
        lines.append(f"| {r['a_over_l0']} | {r['particles']} | " + " | ".join(
            f"{r['us_per_particle_step'][s]:.3f}" for s in stages) + f" | {r['pressure_iterations_per_step']:.1f} | "
            + ", ".join(f"{v:.1f}" for v in r["neighbours_per_particle"].values()) + " |")
    text = "\n".join(lines) + "\n"
    print(text)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "dam_break.md").write_text(text)
    (args.out / "dam_break.json").write_text(json.dumps({"machine": machine, "cases": rows}, indent=2))


if __name__ == "__main__":
    main()
