"""`synergyfit analyse FILE.csv`: what SynergyFit makes of a session recorded elsewhere.

Reads the reaches of the file (`personalizer.recorded`: columns ``theta`` and ``score``, an
optional ``failed``), replays them through the product's personalizer and prints the
recommended θ, its 95 % interval, the verdict and its reason; ``--plot FILE.png`` writes the
preference-map figure of the reports. A file that cannot be read is refused with the line
that breaks it (exit status 1).
"""

import argparse
import sys
from pathlib import Path

from personalizer import recorded, verdict


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", type=Path, metavar="FILE.csv", help="one reach per line")
    parser.add_argument("--theta-column", default="theta", metavar="NAME")
    parser.add_argument("--score-column", default="score", metavar="NAME")
    parser.add_argument(
        "--cost", action="store_true", help="the score column is a cost: lower is better"
    )
    parser.add_argument("--plot", type=Path, metavar="FILE.png", help="the preference map")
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


def analyse(args: argparse.Namespace) -> int:
    try:
        reaches = read(args)
    except (recorded.RecordedFileError, OSError) as error:
        print(f"synergyfit analyse: {args.file}: {error}", file=sys.stderr)
        return 1
    replayed = recorded.replay(reaches)
    result = recorded.assess(replayed)
    print("\n".join(summary(replayed, result)))
    if args.plot is not None:
        from backend.views.reports import figures  # matplotlib: not for --help

        scored = [r for r in reaches if r.score is not None]
        figure = figures.preference_figure(
            [r.theta for r in scored], [r.score for r in scored], recorded.safe_range(reaches)
        )
        figure.savefig(args.plot, dpi=150)
        print(f"wrote {args.plot}")
    return 0
