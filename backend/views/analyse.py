"""`synergyfit analyse FILE.csv`: what SynergyFit makes of a session recorded elsewhere.

Reads the reaches of the file (`personalizer.recorded`: columns ``theta`` and ``score``, an
optional ``failed``), replays them through the product's personalizer (``--personalizer``:
another) and prints the recommended θ, its 95 % interval, the verdict and its reason;
``--plot FILE.png`` writes the preference-map figure of the reports. ``--proposals OUT.csv``
also runs the personalizer open loop on the recorded scores (`personalizer.open_loop`: its own
θ from the recorded first one, inside ``--theta-min``/``--theta-max``), writes
``iteration,theta_recorded,theta_proposed`` for every reach and prints the median and largest
|θ_proposed − θ_recorded|. A file that cannot be read, or proposals that cannot be made, are
refused before anything is printed (exit status 1).
"""

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

from personalizer import open_loop, recorded, registry, verdict


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", type=Path, metavar="FILE.csv", help="one reach per line")
    parser.add_argument("--theta-column", default="theta", metavar="NAME")
    parser.add_argument("--score-column", default="score", metavar="NAME")
    parser.add_argument(
        "--cost", action="store_true", help="the score column is a cost: lower is better"
    )
    parser.add_argument("--plot", type=Path, metavar="FILE.png", help="the preference map")
    parser.add_argument(
        "--personalizer",
        choices=list(registry.TUNINGS),
        default=registry.DEFAULT,
        help=f"the personalizer to replay the session through (default {registry.DEFAULT})",
    )
    parser.add_argument(
        "--proposals",
        type=Path,
        metavar="OUT.csv",
        help="write the θ the personalizer, running free on the recorded scores, sets per reach",
    )
    for bound in ("min", "max"):
        parser.add_argument(
            f"--theta-{bound}",
            type=float,
            metavar="θ",
            help=f"the proposals' {bound}imum θ (default: the personalizer's own, 0.8–2.4; "
            "paper-as-run 0.8–2.6)",
        )
    parser.set_defaults(handler=analyse)


def read(args: argparse.Namespace) -> list[recorded.Reach]:
    """The file's reaches; `RecordedFileError` or `OSError` when it cannot be read."""
    columns = recorded.Columns(theta=args.theta_column, score=args.score_column, cost=args.cost)
    with args.file.open("rb") as file:
        body = file.read(recorded.MAX_BYTES + 1)
    return recorded.parse(recorded.decode(body), columns)


def summary(replayed: recorded.Replayed, result: verdict.Result) -> list[str]:
    """The lines `analyse` prints."""
    reaches = replayed.reaches
    failed = sum(r.score is None for r in reaches)
    lines = [
        f"reaches          {len(reaches)} ({len(reaches) - failed} scored, {failed} failed)",
        f"personalizer     {replayed.name}",
        f"recommended θ    {result.theta:.3f}",
    ]
    if result.lower is not None:
        lines.append(f"95 % interval    {result.lower:.3f}–{result.upper:.3f}")
    else:
        lines.append("95 % interval    none (this personalizer reports no uncertainty)")
    low, high = result.applied_range
    lines += [
        f"θ applied        {low:.3f}–{high:.3f}",
        f"verdict          {result.verdict}: {result.reason}",
    ]
    return lines


def propose(args: argparse.Namespace, reaches: list[recorded.Reach]) -> np.ndarray:
    """The θ the personalizer proposes for each reach, open loop; `ValueError` when the range
    or the first θ does not allow it."""
    return open_loop.proposals(
        args.personalizer,
        [r.theta for r in reaches],
        [r.score for r in reaches],
        args.theta_min,
        args.theta_max,
    )


def write_proposals(path: Path, reaches: list[recorded.Reach], proposed: np.ndarray) -> list[str]:
    """`path` written, one row per reach; the lines `analyse` prints about it."""
    recorded_thetas = np.array([r.theta for r in reaches])
    with path.open("w", newline="") as file:
        writer = csv.writer(file)
        writer.writerow(["iteration", "theta_recorded", "theta_proposed"])
        rows = zip(recorded_thetas.tolist(), proposed.tolist(), strict=True)
        writer.writerows([i, *row] for i, row in enumerate(rows, start=1))
    distance = np.abs(proposed - recorded_thetas)
    return [
        f"proposals        median |θ_proposed − θ_recorded| {np.median(distance):.3f}, "
        f"largest {distance.max():.3f}",
        f"wrote {path}",
    ]


def analyse(args: argparse.Namespace) -> int:
    try:
        reaches = read(args)
    except (recorded.RecordedFileError, OSError) as error:
        print(f"synergyfit analyse: {args.file}: {error}", file=sys.stderr)
        return 1
    notes: list[str] = []
    if args.proposals is not None:
        try:
            notes = write_proposals(args.proposals, reaches, propose(args, reaches))
        except (ValueError, OSError) as error:
            print(f"synergyfit analyse: --proposals: {error}", file=sys.stderr)
            return 1
    replayed = recorded.replay(reaches, args.personalizer)
    result = recorded.assess(replayed)
    print("\n".join([*summary(replayed, result), *notes]))
    if args.plot is not None:
        from backend.views.reports import figures  # matplotlib: not for --help

        scored = [r for r in reaches if r.score is not None]
        figure = figures.preference_figure(
            [r.theta for r in scored], [r.score for r in scored], replayed.safe_range.bounds
        )
        figure.savefig(args.plot, dpi=150)
        print(f"wrote {args.plot}")
    return 0
