"""The ``hydrus-pivot sweep`` and ``hydrus-pivot sweep-report`` subcommands."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ..commands import Command, Context, Flags, Report, add_number
from ..errors import InvalidParamsError
from ..rundir import default_run_dir
from .backends import BACKENDS
from .presets import PRESETS, preset
from .report import draw_report
from .results import SPEC
from .runner import KEEP_RUNS, run_campaign
from .spec import CampaignSpec

__all__ = ["COMMANDS", "SWEEP", "SWEEP_REPORT", "add_workers"]


def add_workers(p: argparse.ArgumentParser, default_text: str = "every core") -> None:
    """Adds ``--workers N``, the campaign's parallel runs (1-4096; default ``default_text``)."""
    add_number(
        p, "--workers", "parallel runs", lo=1, hi=4096, integer=True, default_text=default_text
    )


def _sweep_arguments(p: argparse.ArgumentParser) -> None:

    p.add_argument(
        "spec",
        nargs="?",
        metavar="SPEC.toml",
        help="the campaign spec (TOML); with --resume the folder's own spec.toml by default",
    )
    p.add_argument(
        "--preset", choices=sorted(PRESETS), help="run a built-in campaign instead of SPEC.toml"
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        help="the campaign folder (default runs/sweep-<name>-<time>-<pid>; must be new or empty "
        "unless --resume)",
    )
    add_workers(p, "every core (with --address: the cluster's CPUs)")
    p.add_argument(
        "--backend",
        choices=BACKENDS,
        default="local",
        help="local worker processes or a Ray cluster (pip install 'hydrus-pivot[cluster]') "
        "(default %(default)s)",
    )
    p.add_argument(
        "--address",
        metavar="ADDR",
        help="with --backend ray: the cluster to join (ray.init(address=ADDR), e.g. auto or "
        "ray://head:10001; default: start Ray locally)",
    )
    p.add_argument(
        "--resume", action="store_true", help="continue the campaign in --out: run the missing rows"
    )
    p.add_argument(
        "--allow-import",
        metavar="MODULE",
        action="append",
        help="let the spec's experiment name a function of MODULE (experiment = "
        '"MODULE:function"); a spec names only the registered experiments otherwise. Repeatable '
        "(default: none)",
    )
    p.add_argument(
        "--keep-runs",
        choices=KEEP_RUNS,
        default="failed",
        help="which rows keep a run folder (metrics.json, run.rrd, plots) under DIR/runs "
        "(default %(default)s)",
    )


def _spec(args: argparse.Namespace) -> Any:

    if args.preset and args.spec:
        raise InvalidParamsError("give a SPEC.toml or --preset, not both")
    if args.preset:
        return preset(args.preset)
    if args.spec:
        return CampaignSpec.from_toml(args.spec, args.allow_import or ())
    if args.resume and args.out:
        return CampaignSpec.from_toml(Path(args.out) / SPEC, args.allow_import or ())
    raise InvalidParamsError("give a campaign spec: SPEC.toml or --preset NAME")


def _sweep_run(args: argparse.Namespace, ctx: Context) -> Any:
    """a campaign: every row of a spec's factors, on every core or a Ray cluster

    Runs a campaign: the experiment of SPEC.toml (or --preset) once per row of its factors
    (grids, random draws, replicates), each row with its own run seed, on local worker
    processes or a Ray cluster, with a progress bar. A failing run is a row with its status
    and error. Ctrl-C keeps the finished rows; --resume runs the missing ones. Writes
    results.parquet (one row per run: factors, metrics, status, error, wall time, run seed),
    spec.toml (the resolved spec), summary.json, report.png, one success map per pair of
    grid factors, one line plot per factor and runs/ (the run folders --keep-runs names).
    Exits 3 when a row raised an error or crashed (a run that failed its goal, or was
    infeasible, is a result, not an error).
    """

    spec = _spec(args)
    if args.address and args.backend != "ray":
        raise InvalidParamsError("invalid `--address`: it is for --backend ray")
    if args.resume and not args.out:
        raise InvalidParamsError("--resume needs --out DIR, the campaign to continue")
    out = Path(args.out) if args.out else default_run_dir(f"sweep-{spec.name}")
    return run_campaign(
        spec,
        out,
        workers=args.workers,
        backend=args.backend,
        address=args.address,
        resume=args.resume,
        keep_runs=args.keep_runs,
    )


def _sweep_summary(result: Any, args: argparse.Namespace, ctx: Context) -> Report:
    s = result.summary
    broken = sum(s["status"].get(k, 0) for k in ("error", "crashed"))
    reasons = ", ".join(f"{k} {v}" for k, v in s["failure_reasons"].items()) or "none"
    status = ", ".join(f"{k} {v}" for k, v in s["status"].items())
    out = result.out
    return Report(
        f"Campaign {s['name']} ({s['experiment']}): {s['done']} of {s['rows']} rows",
        [
            ("success rate", f"{s['success_rate']:.1%}"),
            ("status", status),
            ("failure reasons", reasons),
            ("run this time", f"{result.ran} rows on {s['backend']} in {s['wall_s']:.1f} s"),
        ],
        notes=[
            f"wrote {out}/ results.parquet, spec.toml, summary.json, "
            + ", ".join(p.name for p in result.plots),
            f'query it: python -c "import duckdb; duckdb.sql(\\"SELECT status, count(*) '
            f"FROM '{out}/results.parquet' GROUP BY ALL\\\").show()\"",
        ]
        + ([f"{broken} rows raised an error or crashed: see the `error` column"] if broken else []),
        exit_code=3 if broken else 0,
    )


SWEEP: Command[Any] = Command("sweep", Flags(0), _sweep_arguments, _sweep_run, _sweep_summary)


def _report_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("dir", metavar="DIR", help="a campaign folder (results.parquet, spec.toml)")


def _report_run(args: argparse.Namespace, ctx: Context) -> Any:
    """redraw a campaign's plots from its results.parquet

    Redraws the plots of a campaign folder from its results.parquet and spec.toml. Writes
    report.png, map_<a>__<b>.png per pair of grid factors (success rate with the most common
    failure reason, largest force error) and line_<a>.png per grid factor.
    """

    return draw_report(args.dir)


def _report_summary(result: Any, args: argparse.Namespace, ctx: Context) -> Report:
    return Report(
        f"Campaign report of {args.dir}",
        [(p.name, "written") for p in result.files],
    )


SWEEP_REPORT: Command[Any] = Command(
    "sweep-report", Flags(0), _report_arguments, _report_run, _report_summary
)

#: The campaign's subcommands, in the order of ``hydrus-pivot --help``.
COMMANDS: list[Command[Any]] = [SWEEP, SWEEP_REPORT]
