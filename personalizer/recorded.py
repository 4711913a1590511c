"""Sessions recorded by another system: a CSV file of reaches → what SynergyFit makes of them.

A recorded session is a CSV text with a header line naming its columns and one reach per line,
in the order they were made:

- ``theta``: the synergy applied on the reach (within `task.THETA_HARD_MIN`-`THETA_HARD_MAX`);
- ``score``: its score, higher is better (with ``cost``: a cost such as trunk and shoulder
  compensation, lower is better, read as score = −cost), of magnitude at most `MAX_SCORE`;
- ``failed`` (optional): ``1``/``true``/``yes`` for a reach that failed and was repeated (its
  score may be empty; the personalizer does not see it), ``0``/``false``/``no``/empty else.

Other columns are ignored; the names may be chosen (`Columns`). Blank lines are skipped. A
file that breaks any of this is refused with the line that breaks it (`RecordedFileError`).

`replay` feeds the scored reaches, in order, to a personalizer that is told the θ of each
reach as a clinician's hold would tell it (`Personalizer.update(score, theta)`): it learns
from every reach, but chooses none. Its estimate after each reach is what a live session
would have shown; `analyse` reads the verdict from them exactly as a live session's result
is read (`verdict.assess`, the personalizer's own probe amplitude). The safe range of the
analysis is the default one widened to hold every θ the file applied, so a study run to 2.6
is analysed on its own range.
"""

import csv
import dataclasses
import io
import math
from collections.abc import Iterator

from personalizer import base, registry, task, verdict

MAX_REACHES = 1000
"""The most reaches one file may hold (as many as a session may plan)."""
MAX_SCORE = 1e6
"""The largest magnitude of a score or cost (squares and sums of them stay far from overflow;
the paper's score is at most 200, a compensation cost some hundred cm²)."""
MAX_BYTES = 1 << 20
"""The largest file read, in bytes (1 MiB: a thousand reaches with room for other columns)."""
TRUE, FALSE = ("1", "true", "yes", "y"), ("0", "false", "no", "n", "")
"""Values of the ``failed`` column, compared lower-case."""


class RecordedFileError(ValueError):
    """A recorded-session file that cannot be read, and the line (from 1) that breaks it."""

    def __init__(self, line: int, message: str) -> None:
        super().__init__(f"line {line}: {message}")
        self.line = line
        self.message = message


@dataclasses.dataclass(frozen=True)
class Columns:
    """How a file names its columns, and whether its score is a cost."""

    theta: str = "theta"
    score: str = "score"
    failed: str = "failed"
    cost: bool = False
    """The score column is a cost (lower is better): the score is its negative."""


@dataclasses.dataclass(frozen=True)
class Reach:
    line: int
    """Where the reach is in the file, from 1 (the header is line 1)."""
    theta: float
    score: float | None
    """None for a failed reach."""


def decode(body: bytes) -> str:
    """The file's text: UTF-8 (a byte-order mark allowed), no NUL; refused with the line of
    the first byte that is not, and beyond `MAX_BYTES` (with the line it reached)."""
    if len(body) > MAX_BYTES:
        line = body.count(b"\n", 0, MAX_BYTES) + 1
        raise RecordedFileError(line, f"the file is larger than {MAX_BYTES} bytes")
    try:
        text = body.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        line = body.count(b"\n", 0, error.start) + 1
        raise RecordedFileError(line, "the file is not UTF-8 text") from None
    if "\x00" in text:
        raise RecordedFileError(text.count("\n", 0, text.index("\x00")) + 1, "a NUL character")
    return text


def _rows(text: str) -> Iterator[tuple[int, list[str]]]:
    """Each non-blank row with the line it starts on."""
    lines = io.StringIO(text, newline="")
    reader = csv.reader(lines, strict=True)
    line = 1
    while True:
        try:
            row = next(reader)
        except StopIteration:
            return
        except csv.Error as error:
            raise RecordedFileError(reader.line_num, f"not CSV: {error}") from None
        if any(cell.strip() for cell in row):
            yield line, row
        line = reader.line_num + 1


def _number(line: int, column: str, cell: str) -> float:
    try:
        value = float(cell)
    except ValueError:
        raise RecordedFileError(line, f"{column} {cell.strip()[:40]!r} is not a number") from None
    if not math.isfinite(value):
        raise RecordedFileError(line, f"{column} {cell.strip()!r} is not a finite number")
    return value


def _failed(line: int, column: str, cell: str) -> bool:
    value = cell.strip().lower()
    if value not in TRUE + FALSE:
        raise RecordedFileError(line, f"{column} {cell.strip()[:40]!r} is not 1/0, true/false")
    return value in TRUE


def _header(line: int, row: list[str], columns: Columns) -> tuple[int, int, int | None]:
    names = [cell.strip() for cell in row]
    if all(_is_number(name) for name in names):
        raise RecordedFileError(
            line,
            f"no header: the first line must name the columns ({columns.theta}, {columns.score})",
        )
    missing = [c for c in (columns.theta, columns.score) if c not in names]
    if missing:
        shown = ", ".join(repr(n[:40]) for n in names[:20])
        raise RecordedFileError(line, f"no column {missing[0]!r} (the header names {shown})")
    failed = names.index(columns.failed) if columns.failed in names else None
    return names.index(columns.theta), names.index(columns.score), failed


def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def parse(text: str, columns: Columns = Columns()) -> list[Reach]:
    """The reaches of a recorded session, in order; `RecordedFileError` names the line of the
    first problem: no header, a missing column, a value that is not a finite number, a θ
    outside the hard limits, more than `MAX_REACHES` reaches, or none scored."""
    rows = _rows(text)
    first = next(rows, None)
    if first is None:
        raise RecordedFileError(1, "the file is empty")
    theta_at, score_at, failed_at = _header(*first, columns)
    reaches: list[Reach] = []
    last = first[0]
    for line, row in rows:
        last = line
        if len(reaches) == MAX_REACHES:
            raise RecordedFileError(line, f"more than {MAX_REACHES} reaches in one file")
        if len(row) <= max(theta_at, score_at):
            raise RecordedFileError(line, f"{len(row)} values; the header names {len(first[1])}")
        theta = _number(line, columns.theta, row[theta_at])
        if not task.THETA_HARD_MIN <= theta <= task.THETA_HARD_MAX:
            raise RecordedFileError(
                line,
                f"{columns.theta} {theta} is outside the hard limits "
                f"{task.THETA_HARD_MIN}-{task.THETA_HARD_MAX}",
            )
        failed = row[failed_at] if failed_at is not None and failed_at < len(row) else ""
        if _failed(line, columns.failed, failed):
            reaches.append(Reach(line, theta, None))
            continue
        value = _number(line, columns.score, row[score_at])
        if abs(value) > MAX_SCORE:
            raise RecordedFileError(line, f"{columns.score} {value:g} is beyond ±{MAX_SCORE:g}")
        reaches.append(Reach(line, theta, -value if columns.cost else value))
    if not any(r.score is not None for r in reaches):
        raise RecordedFileError(last + 1 if not reaches else last, "no scored reach")
    return reaches


def safe_range(reaches: list[Reach]) -> task.SafeRange:
    """The default safe range, widened to every θ the session applied, at the default step."""
    thetas = [r.theta for r in reaches]
    return task.SafeRange(min(task.THETA_MIN, *thetas), max(task.THETA_MAX, *thetas))


@dataclasses.dataclass(frozen=True)
class Replayed:
    """A recorded session as a personalizer saw it."""

    reaches: list[Reach]
    steps: list[base.StepResult | None]
    """The personalizer's update after each reach (its θ: what it would have asked for next);
    None for a failed reach."""
    personalizer: base.Personalizer
    """After the last reach."""
    name: str
    safe_range: task.SafeRange


def replay(reaches: list[Reach], name: str | None = None) -> Replayed:
    """`reaches` fed in order to the personalizer `name` (None: the product's default), on the
    session's `safe_range`, starting at the first reach's θ."""
    name = registry.DEFAULT if name is None else name
    safe = safe_range(reaches)
    p = registry.create(name, safe_range=safe, theta_0=reaches[0].theta)
    steps: list[base.StepResult | None] = []
    for reach in reaches:
        if reach.score is None:
            steps.append(None)
            continue
        p.update(reach.score, theta=reach.theta)
        steps.append(p.last)
    return Replayed(reaches, steps, p, name, safe)


def probe_amplitude(settings: object) -> float:
    """How far the personalizer's own probe moves θ from θ̂ (0 for one without a probe)."""
    return getattr(settings, "dither_amplitude", 0.0)


def assess(replayed: Replayed) -> verdict.Result:
    """The recorded session's result, read as a live session's is."""
    scored = [(r, s) for r, s in zip(replayed.reaches, replayed.steps, strict=True) if s]
    return verdict.assess(
        [s.theta_hat for _, s in scored],
        [s.uncertainty for _, s in scored],
        [r.theta for r, _ in scored],
        [r.score for r, _ in scored],
        probe_amplitude=probe_amplitude(replayed.personalizer.settings),
        theta_min=replayed.safe_range.theta_min,
        theta_max=replayed.safe_range.theta_max,
    )
