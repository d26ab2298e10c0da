"""``rollerrig``: headless runner of the HIL scenarios (paper section 4).

::

    rollerrig run SCENARIO [--out DIR] [--overwrite] [--set key=value ...] [--mat] [--no-plots] [--quiet]
    rollerrig check RESULTS_DIR [--scenario FILE]
    rollerrig validate CONFIG [--set key=value ...]
    rollerrig list [FOLDER]
    rollerrig init DIR [--force]
    rollerrig report RESULTS_DIR... [--out report.html]
    rollerrig dashboard [SCENARIO] [--host H] [--port P] [--set key=value ...]
    rollerrig fmu export SCENARIO --part hil|rig --out FILE.fmu [--step S] [--set key=value ...]
    rollerrig sweep SWEEP [--scheduler ADDRESS] [--workers N] [--out DIR] [--dry-run]
                    [--retry-failed] [--overwrite] [--no-plots] [--quiet]

``SCENARIO`` is a file or the name of a shipped scenario (``scenario1_hunting``, ``rollerrig
list``). ``run`` writes into DIR (default ``results/<name>``) the files of
:mod:`rollerrig.results`, provenance included; a DIR that already holds a run is refused
unless ``--overwrite`` (:func:`rollerrig.results.check_output_folder`); ``check`` compares
DIR/metrics.json with the ``[acceptance]`` table of DIR/config.toml (or ``--scenario``), as
:func:`rollerrig.metrics.run_criteria` fits it to the run, and prints a table; ``validate``
loads a scenario, vehicle or rig file and the files it names (profiles read, a scenario's model
built: it refuses what ``run`` would) without running anything;
``list`` shows the shipped scenarios and sweeps and those below FOLDER (default: the current
folder, :mod:`rollerrig.catalog`); ``init`` writes a working folder of editable copies
(:mod:`rollerrig.workdir`); ``report`` writes one self-contained HTML page of result folders
(:mod:`rollerrig.report`); ``dashboard`` starts the viser web dashboard
(:func:`rollerrig.dashboard.app.main`, ``docs/dashboard.md``); ``sweep`` runs a test campaign on Dask
(:mod:`rollerrig.campaign`, ``docs/campaigns.md``): a sweep file or a name in ``data/sweeps/``,
results into DIR (default ``results/<sweep name>``), runs already finished there are skipped;
``--dry-run`` lists the runs without running them; ``fmu export`` writes the scenario's HIL
simulation or its rig as an FMI 2.0 co-simulation FMU (:mod:`rollerrig.fmu_export`,
``docs/fmi.md``), with the communication step ``--step`` (default ``hil.dt``).

Exit codes: 0 success; 1 a run failed or was interrupted (what it computed is saved) or a check
failed (``sweep``: a run of the campaign failed, or the campaign was interrupted); 2 bad input
(one message naming the file and key; nothing runs).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rollerrig import __version__
from rollerrig.rig_model.base.config import ConfigError, load_toml, read_toml
from rollerrig.rig_model.base.rig import load_rig
from rollerrig.rig_model.base.vehicle import load_vehicle

if TYPE_CHECKING:
    from rollerrig.scenario import Scenario
    from rollerrig.sweep import Sweep

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2

__all__ = ["EXIT_BAD_INPUT", "EXIT_FAILED", "EXIT_OK", "main"]


def _add_output_options(parser: argparse.ArgumentParser, folder: str, plots: str) -> None:
    """``--overwrite`` (write into ``folder``, refused by default), ``--no-plots`` (skip ``plots``) and
    ``--quiet`` (no progress bar): the options of a command that writes a results folder."""
    parser.add_argument("--overwrite", action="store_true", help=f"write into {folder} (default: refused)")
    parser.add_argument("--no-plots", action="store_true", help=f"do not write {plots}")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="rollerrig", description="HIL simulator of the 1:5 MDM bogie roller rig (headless runner)"
    )
    p.add_argument("--version", action="version", version=f"rollerrig {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a scenario headless and write its results")
    run.add_argument("scenario", help="scenario TOML file or name of a shipped scenario (rollerrig list)")
    run.add_argument("--out", type=Path, help="output directory (default results/<name>)")
    run.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario value by dotted key, e.g. hil.adhesion.mu_static=0.04",
    )
    _add_output_options(run, "an output folder that already holds a run", "the PNG plots")
    run.add_argument("--mat", action="store_true", help="also write timeseries.mat (MATLAB)")
    run.add_argument(
        "--realtime-cpu", type=int, default=None, metavar="N", help="run the simulation on CPU N (Linux)"
    )
    run.add_argument(
        "--realtime-priority", type=int, default=None, metavar="P",
        help="a paced run's thread under SCHED_FIFO at priority P (1-99; needs root, CAP_SYS_NICE or an "
        "rtprio limit; docs/scenarios.md, Performance)",
    )  # fmt: skip
    check = sub.add_parser("check", help="compare a run's metrics with the scenario's [acceptance]")
    check.add_argument("results", type=Path, help="directory written by 'rollerrig run'")
    check.add_argument("--scenario", help="take [acceptance] from this scenario instead of DIR/config.toml")
    val = sub.add_parser("validate", help="check a scenario, vehicle or rig file without running")
    val.add_argument("config", help="TOML file (scenario, data/vehicles/*, data/rigs/*) or scenario name")
    val.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    lst = sub.add_parser("list", help="list the shipped scenarios and sweeps and those in a folder")
    lst.add_argument("folder", nargs="?", type=Path, default=None, help="where to look (default: here)")
    init = sub.add_parser("init", help="write a working folder of editable copies of the shipped files")
    init.add_argument("dir", type=Path, help="folder to create (refused if it exists and is not empty)")
    init.add_argument("--force", action="store_true", help="write into an existing folder, replacing copies")
    rep = sub.add_parser("report", help="one self-contained HTML report of result folders")
    rep.add_argument("results", nargs="+", type=Path, help="folders written by 'rollerrig run'")
    rep.add_argument("--out", type=Path, default=Path("report.html"), help="HTML file (default report.html)")
    sweep = sub.add_parser("sweep", help="run a test campaign (parameter sweep, Monte Carlo) on Dask")
    sweep.add_argument("sweep", help="sweep TOML file or name in data/sweeps/")
    sweep.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="submit to this Dask scheduler (tcp://HOST:PORT) instead of a local cluster",
    )
    sweep.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="worker processes of the local cluster (default: one per core)",
    )
    sweep.add_argument("--out", type=Path, help="results folder (default results/<sweep name>)")
    sweep.add_argument(
        "--dry-run", action="store_true", help="list the runs (and which have finished); run nothing"
    )
    _add_output_options(sweep, "a folder that holds another campaign or other results", "the campaign plots")
    sweep.add_argument("--retry-failed", action="store_true", help="run the failed runs of the folder again")
    fmu = sub.add_parser("fmu", help="FMI co-simulation: export a scenario as an FMU (docs/fmi.md)")
    fmu_sub = fmu.add_subparsers(dest="fmu_command", required=True)
    exp = fmu_sub.add_parser("export", help="write the scenario's HIL simulation or rig as an FMI 2.0 CS FMU")
    exp.add_argument("scenario", help="scenario TOML file or name of a shipped scenario")
    exp.add_argument(
        "--part", choices=("hil", "rig"), required=True, help="hil: the whole loop; rig: the hardware"
    )
    exp.add_argument("--out", type=Path, required=True, help="the FMU file (.fmu)")
    exp.add_argument("--step", type=float, help="default communication step [s], a multiple of hil.dt")
    exp.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    sub.add_parser(
        "dashboard",
        add_help=False,
        help="start the web dashboard (rollerrig dashboard --help for its options)",
    )  # its arguments are parsed by rollerrig.dashboard.app.main
    return p


def _run(args: argparse.Namespace) -> int:
    from rollerrig.cpu_affinity import check_realtime, realtime
    from rollerrig.metrics import SUMMARY_KEYS
    from rollerrig.results import check_output_folder, prepare_output_folder, run_and_write
    from rollerrig.scenario import load_scenario
    from rollerrig.simulation import HilSimulation

    overrides = list(args.overrides)
    if args.mat:
        overrides.append("output.mat=true")
    if args.no_plots:
        overrides.append("output.plots=false")
    scenario = load_scenario(args.scenario, overrides)
    out = args.out or Path("results") / scenario.config.name
    check_output_folder(out, scenario, overwrite=args.overwrite)
    c = scenario.config
    paced = c.pacing == "realtime"
    try:
        check_realtime(args.realtime_cpu, args.realtime_priority, paced)
    except (ValueError, OSError) as exc:
        raise ConfigError(f"--realtime-cpu/--realtime-priority: {exc}") from None
    print(f"rollerrig: {c.name} ({c.backend}, {c.duration} s) -> {out}")
    start_time, start = datetime.now(UTC), time.perf_counter()
    try:
        sim = HilSimulation(scenario)
    except ConfigError:
        raise
    except KeyboardInterrupt:
        print("rollerrig: interrupted while building the model; nothing was simulated", file=sys.stderr)
        return EXIT_FAILED
    except Exception as exc:  # noqa: BLE001 - reported as one message
        print(f"rollerrig run: could not build the model: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_FAILED
    prepare_output_folder(out, overwrite=args.overwrite)  # only now: a failed build loses nothing
    placement = None
    if args.realtime_cpu is not None or args.realtime_priority is not None:
        placement = realtime(args.realtime_cpu, args.realtime_priority, paced)
    metrics = run_and_write(out, sim, start_time, start, progress=not args.quiet, during_run=placement)
    if sim.failure is not None:
        print(f"rollerrig: run stopped: {sim.failure}", file=sys.stderr)
        print(f"rollerrig: results up to t = {sim.t:.3f} s saved in {out}", file=sys.stderr)
        return EXIT_FAILED
    print(json.dumps({k: metrics.get(k) for k in SUMMARY_KEYS}, indent=1))
    if "pacing" in metrics:
        p = metrics["pacing"]
        print(
            f"rollerrig: real-time pacing: {p['overruns']} overruns in {p['ticks']} ticks "
            f"({p['overruns_off_cpu']} with the thread off the CPU), worst lateness "
            f"{p['worst_lateness_ms']:.2f} ms, idle {100 * p['idle_share']:.0f} % of the time"
        )
    print(f"rollerrig: results in {out}")
    return EXIT_OK


def _check(args: argparse.Namespace) -> int:
    from rollerrig.metrics import check_acceptance, format_acceptance, run_criteria
    from rollerrig.scenario import AcceptanceConfig, ScenarioConfig, load_scenario

    metrics_path = args.results / "metrics.json"
    if not metrics_path.is_file():
        raise ConfigError(
            f"{metrics_path}: file not found (run 'rollerrig run ... --out {args.results}' first)"
        )
    try:
        metrics = json.loads(metrics_path.read_text())
    except json.JSONDecodeError as exc:
        raise ConfigError(f"{metrics_path}: not valid JSON: {exc}") from None
    config = load_toml(args.results / "config.toml", ScenarioConfig)
    if args.scenario is not None:
        acceptance: AcceptanceConfig = load_scenario(args.scenario).config.acceptance
    else:
        acceptance = config.acceptance
    table, notes = run_criteria(acceptance.model_dump(), metrics, config)
    if metrics.get("note"):  # why the run has no metrics (written by rollerrig.results.write_results)
        print(f"rollerrig check: the run's metrics.json notes: {metrics['note']}")
    for note in notes:
        print(f"rollerrig check: {note}")
    rows = check_acceptance(metrics, table)
    if not rows:
        print("rollerrig check: the scenario has no [acceptance] criteria")
        return EXIT_OK
    print(format_acceptance(rows))
    pacing = metrics.get("pacing") or {}
    if pacing.get("overruns") and "own_overruns" in pacing:  # (older runs did not split them)
        print(
            f"rollerrig check: of the {pacing['overruns']} late ticks, {pacing['overruns_off_cpu']} were "
            f"late because the simulation thread was off its CPU (preempted or blocked; rollerrig.pacing), "
            f"{pacing['own_overruns']} on the model's account"
        )
    missing = [r["criterion"] for r in rows if r["value"] is None]
    if missing:
        whose = " (the criteria of --scenario, not of the run)" if args.scenario else ""
        print(
            f"rollerrig check: {len(missing)} criteria (n/a) ask for what the run did not compute: "
            f"{'; '.join(missing)}{whose}"
        )
    status = metrics.get("status", "complete")
    if status != "complete":
        print(f"run status: {status}")
    failed = [r for r in rows if not r["ok"]]
    if failed or status != "complete":
        print(f"rollerrig check: {len(failed)} of {len(rows)} criteria failed", file=sys.stderr)
        return EXIT_FAILED
    print(f"rollerrig check: all {len(rows)} criteria met")
    return EXIT_OK


def _validate(args: argparse.Namespace) -> int:
    from rollerrig.rig_model.profiles import build_profile
    from rollerrig.scenario import ScenarioConfig, config_file_kind, load_scenario, resolve_scenario_path
    from rollerrig.sweep import load_sweep, resolve_sweep_path

    try:
        path = resolve_scenario_path(args.config)
    except ConfigError as not_a_scenario:
        try:
            path = resolve_sweep_path(args.config)
        except ConfigError:
            raise not_a_scenario from None
    data = read_toml(path)
    kind = config_file_kind(data)
    if kind == "sweep":  # its runs are validated there
        sweep = load_sweep(path)
        print(
            f"{path}: a sweep file, valid: '{sweep.config.name}' over scenario {sweep.base.name}, "
            f"{len(sweep.runs)} runs (rollerrig sweep {args.config} --dry-run lists them)"
        )
        if args.overrides:
            raise ConfigError(f"{path}: --set applies to scenarios; a sweep sets its runs' values itself")
        return EXIT_OK
    if kind == "scenario" or args.overrides:
        s = load_scenario(path, args.overrides)
        seconds = _build_check(s)
        c = s.config
        print(
            f"{path}: valid scenario '{c.name}' (backend {c.backend}, duration {c.duration} s, "
            f"solver {c.solver.kind} h = {c.solver.step} s, HIL dt = {c.hil.dt} s, "
            f"window {list(s.window)} s; model built in {seconds:.1f} s)"
        )
    elif kind == "rig":
        rig = load_rig(path.resolve())
        build_profile(rig.roller.profile, rig.roller.radius, rig.scaling.phi_L, body="roller")
        print(f"{path}: valid rig file (roller profile read)")
    elif kind == "vehicle":
        vehicle = load_vehicle(path.resolve())
        phi = load_rig(ScenarioConfig.model_fields["rig"].default).scaling.phi_L  # a scenario's default rig
        radius = vehicle.wheelset.nominal_wheel_radius / phi
        build_profile(vehicle.wheel_profile, radius, phi, body="wheel")
        print(f"{path}: valid vehicle file (wheel profile read)")
    else:
        load_scenario(path)  # reports what a scenario is missing
    return EXIT_OK


def _build_check(scenario: Scenario) -> float:
    """Build ``scenario``'s simulation as ``run`` does, without running it, so that ``validate``
    refuses what ``run`` would refuse before its first tick (profile files, speeds against the
    rig's limits, radius ratios, ...); returns the build's wall time [s]. A failure is a
    :class:`ConfigError` naming the scenario."""
    from rollerrig.simulation import HilSimulation

    start = time.perf_counter()
    try:
        HilSimulation(scenario)
    except ConfigError:
        raise
    except Exception as exc:  # noqa: BLE001 - reported as one message
        cause = f"{type(exc).__name__}: {exc}"
        raise ConfigError(f"{scenario.source}: the model cannot be built: {cause}") from None
    return time.perf_counter() - start


def _list(args: argparse.Namespace) -> int:
    from rollerrig.catalog import format_catalog, local_entries, shipped_entries

    folder = (args.folder or Path.cwd()).resolve()
    if not folder.is_dir():
        raise ConfigError(f"{args.folder}: not a folder")
    print(format_catalog(shipped_entries() + local_entries(folder), folder), end="")
    return EXIT_OK


def _init(args: argparse.Namespace) -> int:
    from rollerrig.workdir import init_working_folder

    written = init_working_folder(args.dir, force=args.force)
    print(f"rollerrig init: {len(written)} files in {args.dir} (see {args.dir / 'README.md'})")
    scenario = args.dir / "scenarios" / "scenario1_hunting_smoke.toml"
    if scenario.is_file():
        print(f"  try: rollerrig run {scenario} --set hil.adhesion.mu_static=0.04")
    return EXIT_OK


def _report(args: argparse.Namespace) -> int:
    from rollerrig.report import write_report

    out = write_report(args.results, args.out)
    print(f"rollerrig report: {len(args.results)} run(s) -> {out}")
    return EXIT_OK


def _fmu(args: argparse.Namespace) -> int:
    from rollerrig.fmu_export import export_fmu
    from rollerrig.scenario import load_scenario

    scenario = load_scenario(args.scenario, args.overrides)
    _build_check(scenario)  # what the FMU would refuse at its initialisation, refused here
    out = export_fmu(scenario, args.part, args.out, args.step)
    print(f"rollerrig fmu export: {scenario.config.name} --part {args.part} -> {out}")
    return EXIT_OK


def _sweep(args: argparse.Namespace) -> int:
    from rollerrig.campaign_report import format_plan
    from rollerrig.campaign_store import CampaignStore, check_campaign_folder, run_states
    from rollerrig.sweep import load_sweep

    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers {args.workers}: must be at least 1")
    if args.workers is not None and args.scheduler is not None:
        raise ConfigError(
            "--workers sets the size of the local cluster; with --scheduler the cluster has its own"
        )
    sweep = load_sweep(args.sweep)
    out = args.out or Path("results") / sweep.config.name
    states = run_states(out, (r.run_id for r in sweep.runs))
    if args.dry_run:
        print(format_plan(sweep, states))
        return EXIT_OK
    retried = args.retry_failed and any(state != "complete" for state in states.values())
    if len(states) == len(sweep.runs) and not retried:  # nothing to run: no Dask, no cluster
        with CampaignStore.open(out, sweep, args.overwrite) as store:
            rows = store.rows()
        print(f"rollerrig sweep: {sweep.config.name}, all {len(sweep.runs)} runs finished in {out}")
        return _campaign_end(args, sweep, out, rows, 0, len(rows), False)
    from rollerrig.campaign import run_campaign, usable_cores

    check_campaign_folder(out, sweep, args.overwrite)  # refused before the cluster is announced
    where = args.scheduler or f"a local cluster of {args.workers or usable_cores()} worker processes"
    print(f"rollerrig sweep: {sweep.config.name}, {len(sweep.runs)} runs on {where} -> {out}")
    result = run_campaign(
        sweep,
        out,
        scheduler=args.scheduler,
        workers=args.workers,
        retry_failed=args.retry_failed,
        progress=not args.quiet,
        overwrite=args.overwrite,
    )
    return _campaign_end(args, sweep, out, result.rows, result.ran, result.skipped, result.interrupted)


def _campaign_end(
    args: argparse.Namespace,
    sweep: Sweep,
    out: Path,
    rows: list[dict[str, Any]],
    ran: int,
    skipped: int,
    interrupted: bool,
) -> int:
    """The summary, plots and exit code of a campaign (run now or finished before)."""
    from rollerrig.campaign_report import format_summary, plot_campaign

    print(format_summary(sweep, rows, ran, skipped, interrupted))
    if not args.no_plots:
        plots = plot_campaign(out / "plots", sweep, rows)
        if plots:
            print(f"rollerrig sweep: {len(plots)} plots in {out / 'plots'}")
    print(f"rollerrig sweep: table {out / 'campaign.parquet'} and {out / 'campaign.csv'}")
    if interrupted:
        print("rollerrig sweep: interrupted; run the same command again to run the rest", file=sys.stderr)
        return EXIT_FAILED
    if len(rows) != len(sweep.runs) or any(r["status"] != "complete" for r in rows):
        print("rollerrig sweep: not every run is complete (see the failed runs above)", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``rollerrig`` console script; returns the exit code."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["dashboard"]:
        from rollerrig.dashboard.app import main as dashboard_main

        return dashboard_main(argv[1:])
    args = _parser().parse_args(argv)
    handlers = {
        "run": _run,
        "check": _check,
        "validate": _validate,
        "list": _list,
        "init": _init,
        "report": _report,
        "sweep": _sweep,
        "fmu": _fmu,
    }
    handler = handlers[args.command]
    try:
        return handler(args)
    except ConfigError as exc:
        print(f"rollerrig {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:  # outside the runs' own Ctrl-C handling (e.g. while plotting)
        print(f"rollerrig {args.command}: interrupted", file=sys.stderr)
        return EXIT_FAILED


if __name__ == "__main__":
    sys.exit(main())
