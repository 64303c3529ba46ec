"""The ``mpsph`` command line.

Exit codes: 0 success; 1 a case of the study failed (the others ran, see the summary);
2 bad input (study file, plugin name, arguments); 3 a plugin failed to load.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .errors import MpsphError, PluginError, StudyError

EXIT_OK, EXIT_CASE_FAILED, EXIT_BAD_INPUT, EXIT_PLUGIN = 0, 1, 2, 3


def _registry():
    from .registry import default_registry

    return default_registry()


def _cmd_run(args: argparse.Namespace) -> int:
    from .runner import run_study
    from .study import load_study

    study = load_study(args.study, _registry())
    result = run_study(study, args.out, quiet=args.quiet, workers=args.workers, rerun=args.rerun,
                       scheduler=args.scheduler)
    if not args.quiet:
        _print_rows(result.rows)
        print(f"results: {result.out}  (summary.json, summary.csv, report.md, *.png; "
              f"open <method>/l0=*/particles.pvd in ParaView)")
    for row in result.failed:
        print(f"FAILED {row['case']}: {row['diagnosis']}", file=sys.stderr)
    return EXIT_CASE_FAILED if result.failed else EXIT_OK


def _cmd_report(args: argparse.Namespace) -> int:
    from .runner import report_study

    result = report_study(args.study, args.out, registry=_registry())
    if not args.quiet:
        _print_rows(result.rows)
        print(f"report: {result.out / 'report.md'}")
    return EXIT_CASE_FAILED if result.failed else EXIT_OK


def _workers(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number of processes >= 1, got {text}")
    return value


def _print_rows(rows: list[dict]) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title="cases")
    keys = ["case", "particles", "steps", "wall_seconds", "us_per_particle_step", "status"]
    extra = [k for k in rows[0] if k.endswith(("_error_max", "_ratio", "_noise", "_shift"))] if rows else []
    for k in keys + extra:
        table.add_column(k)
    for r in rows:
        table.add_row(*[f"{r.get(k):.4g}" if isinstance(r.get(k), float) else str(r.get(k)) for k in keys + extra])
    Console().print(table)


def _cmd_validate(args: argparse.Namespace) -> int:
    from .study import load_study

    from .runner import study_jobs

    study = load_study(args.study, _registry())
    cases = len(study_jobs(study))
    ref = (f" + the reference run {study.reference_run[0]} at l0 = {study.reference_run[1]:g} m"
           if cases > len(study.methods) * len(study.resolutions) else "")
    print(f"{args.study}: valid study '{study.name}': {len(study.methods)} method(s) x "
          f"{len(study.resolutions)} resolution(s){ref} = {cases} case(s), output {study.output}")
    return EXIT_OK


def _cmd_plugins(args: argparse.Namespace) -> int:
    from .components import KINDS

    reg = _registry()
    if args.json:
        out = {"plugins": [{"name": p.name, "module": p.module, "distribution": p.distribution,
                            "builtin": p.builtin, "components": [list(c) for c in p.components]} for p in reg.plugins()],
               "blocked": list(reg.blocked),
               "components": {kind: {name: {"plugin": reg.origin(kind, name),
                                            "doc": (reg.get(kind, name).__doc__ or "").strip().splitlines()[0],
                                            "parameters": [vars(p) for p in reg.parameters(kind, name)]}
                                     for name in reg.names(kind)} for kind in KINDS}}
        print(json.dumps(out, indent=2, default=str))
        return EXIT_OK
    for p in reg.plugins():
        origin = "built-in" if p.builtin else f"third-party ({p.distribution or 'registered in code'})"
        print(f"{p.name}  [{origin}]  {p.module}")
    if reg.blocked:
        print(f"blocked: {', '.join(reg.blocked)}")
    for kind in KINDS:
        print(f"\n{kind}:")
        for name in reg.names(kind):
            cls = reg.get(kind, name)
            print(f"  {name}  ({reg.origin(kind, name)}): {(cls.__doc__ or '').strip().splitlines()[0]}")
            for prm in reg.parameters(kind, name):
                print(f"      {prm.name} [{prm.unit}] = {prm.default!r}  ({prm.type}) {prm.description}")
    return EXIT_OK


def _cmd_schema(args: argparse.Namespace) -> int:
    if args.markdown:
        from .study_format import study_format_markdown

        sys.stdout.write(study_format_markdown(_registry()))
        return EXIT_OK
    from .study import study_schema

    print(json.dumps(study_schema(_registry()), indent=2))
    return EXIT_OK


def _cmd_render(args: argparse.Namespace) -> int:
    from .render import find_cases, render_case

    cases = find_cases(args.run)
    fields = args.field or ["p"]
    for case in cases:
        r = render_case(case, fields, animation=None if args.animation == "none" else args.animation, fps=args.fps,
                        width=args.width)
        if not args.quiet:
            n = sum(len(v) for v in r.pngs.values())
            anims = ", ".join(p.name for p in r.animations.values())
            print(f"{case}: {n} PNG(s){', ' + anims if anims else ''}")
    return EXIT_OK


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="mpsph", description="Compare particle methods (MPS, SPH-kernel MPS, "
                                "ISPH) on free-surface flows: run YAML studies, list plugins.",
                                epilog="exit codes: 0 ok, 1 a case failed, 2 bad input, 3 a plugin failed to load")
    p.add_argument("--quiet", "-q", action="store_true", help="print only errors")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    run = sub.add_parser("run", help="run a study: every method at every resolution")
    run.add_argument("study", type=Path, help="the study file (YAML)")
    run.add_argument("--out", type=Path, default=None, help="output folder (default: the study's 'output')")
    run.add_argument("--workers", "-j", type=_workers, default=1,
                     help="cases run in this many processes at once (default 1)")
    run.add_argument("--scheduler", default=None, metavar="ADDRESS",
                     help="run the cases on dask.distributed: 'local' (a LocalCluster of --workers processes) "
                          "or a scheduler address such as tcp://host:8786")
    run.add_argument("--rerun", action="store_true",
                     help="run every case again, even those stored under their present configuration")
    run.add_argument("--quiet", "-q", action="store_true", default=argparse.SUPPRESS, help="print only errors")
    run.set_defaults(func=_cmd_run)
    rep = sub.add_parser("report", help="rebuild a study's report (report.md, figures, summary) from its stored cases")
    rep.add_argument("study", type=Path, help="the study file (YAML)")
    rep.add_argument("--out", type=Path, default=None, help="output folder (default: the study's 'output')")
    rep.add_argument("--quiet", "-q", action="store_true", default=argparse.SUPPRESS, help="print only errors")
    rep.set_defaults(func=_cmd_report)
    val = sub.add_parser("validate", help="check a study file against the installed plugins without running it")
    val.add_argument("study", type=Path, help="the study file (YAML)")
    val.set_defaults(func=_cmd_validate)
    plg = sub.add_parser("plugins", help="list plugins, their components, parameters, units and defaults")
    plg.add_argument("--json", action="store_true", help="machine-readable output")
    plg.set_defaults(func=_cmd_plugins)
    ren = sub.add_parser("render", help="draw PNG snapshots and an animation of a run with pyvista, off-screen",
                         description="Draw every snapshot of a run as render_<field>_<t>s.png (fluid coloured by the "
                         "field, walls grey, a colour bar with the unit, the time in the corner) and an animation "
                         "render_<field>.gif (or .mp4), into each case folder. Needs the extra 'render' (pyvista).")
    ren.add_argument("run", type=Path, help="a case folder (<out>/<method>/l0=<spacing>/, with particles.pvd) "
                     "or a study's output folder (every case under it)")
    ren.add_argument("--field", "-f", action="append", choices=["p", "speed", "mu", "pressure", "velocity", "viscosity"],
                     help="colour by pressure (p, Pa), velocity magnitude (speed, m/s) or viscosity (mu, Pa s, log "
                          "scale); repeat for several (default p)")
    ren.add_argument("--animation", choices=["gif", "mp4", "none"], default="gif",
                     help="animation format (mp4 needs imageio-ffmpeg; default gif)")
    ren.add_argument("--fps", type=float, default=4.0, help="animation frames per second (default 4)")
    ren.add_argument("--width", type=_workers, default=1600, metavar="PIXELS",
                     help="picture width in pixels (default 1600; the height follows the domain)")
    ren.add_argument("--quiet", "-q", action="store_true", default=argparse.SUPPRESS, help="print only errors")
    ren.set_defaults(func=_cmd_render)
    sch = sub.add_parser("schema", help="print the JSON Schema of study files for the installed plugins")
    sch.add_argument("--markdown", action="store_true",
                     help="the study format as a Markdown page instead (docs/study_format.md is generated so)")
    sch.set_defaults(func=_cmd_schema)
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        return args.func(args)
    except StudyError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except PluginError as exc:
        print(f"plugin error: {exc}", file=sys.stderr)
        return EXIT_PLUGIN
    except MpsphError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("interrupted; finished cases are stored: run the study again to resume", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
