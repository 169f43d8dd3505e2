"""The ``drivectl`` command line: thin; it parses, calls and prints."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from drivectl import __version__
from drivectl.errors import DrivectlError

EXIT_USAGE = 2


def _progress_bar(k: int, n: int) -> None:
    width = 40
    filled = width * k // max(n, 1)
    sys.stderr.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {k}/{n} samples")
    if k >= n:
        sys.stderr.write("\n")
    sys.stderr.flush()


def cmd_sim(args: argparse.Namespace) -> int:
    from drivectl.config import load_drive_config, load_scenario
    from drivectl.output import format_summary, write_outputs
    from drivectl.sim import simulate

    scenario = load_scenario(args.scenario)
    drive = load_drive_config(args.config)
    show_progress = sys.stderr.isatty() and scenario.samples >= 50_000
    result = simulate(
        scenario, drive, seed=args.seed, progress=_progress_bar if show_progress else None
    )
    written = write_outputs(result, Path(args.out)) if args.out else []
    if args.json:
        print(json.dumps(result.summary))
    else:
        print(format_summary(result.summary))
        for path in written:
            print(f"wrote {path}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="drivectl", description="Adaptive velocity loop for a motor drive over CAN."
    )
    parser.add_argument("--version", action="version", version=f"drivectl {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    sim = sub.add_parser("sim", help="run a scenario against the emulated motor in simulated time")
    sim.add_argument("scenario", help="scenario YAML file")
    sim.add_argument(
        "--config", default="config/drive.yaml", help="drive config (default: %(default)s)"
    )
    sim.add_argument("--out", help="directory for samples.csv, summary.json and plots")
    sim.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    sim.add_argument("--seed", type=int, help="override the scenario's seed")
    sim.set_defaults(func=cmd_sim)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        code: int = args.func(args)
    except DrivectlError as exc:
        print(str(exc), file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        return 130
    return code


if __name__ == "__main__":
    sys.exit(main())
