"""Recorded sessions: a CSV file read into reaches, each bad file refused with its line."""

import pytest

from personalizer import recorded, registry, task
from personalizer.recorded import Columns, RecordedFileError
from tests.personalizer.sessions import sweep_csv


def test_parse_reads_theta_score_and_failed_reaches_in_order() -> None:
    text = "Trial,Theta,J,Failed\n1,1.0,50,0\n\n2,1.05,,yes\n3,1.1,55.5,false\n"
    reaches = recorded.parse(text, Columns(theta="Theta", score="J", failed="Failed"))
    assert reaches == [
        recorded.Reach(2, 1.0, 50.0),
        recorded.Reach(4, 1.05, None),
        recorded.Reach(5, 1.1, 55.5),
    ]


def test_a_cost_is_read_as_its_negative() -> None:
    reaches = recorded.parse("theta,cost\n1.0,35\n", Columns(score="cost", cost=True))
    assert reaches[0].score == -35.0


@pytest.mark.parametrize(
    ("text", "line", "words"),
    [
        ("", 1, "empty"),
        ("\n\n", 1, "empty"),
        ("1.0,50\n1.1,52\n", 1, "no header"),
        ("theta,cost\n1.0,50\n", 1, "no column 'score'"),
        ("theta,score\n1.0,50\n1.1,abc\n", 3, "'abc' is not a number"),
        ("theta,score\n1.0,nan\n", 2, "not a finite number"),
        ("theta,score\n1.0,50\ninf,50\n", 3, "not a finite number"),
        ("theta,score\n1.0,50\n3.5,50\n", 3, "outside the hard limits"),
        ("theta,score\n1.0,50\n1.1,1e308\n", 3, "beyond ±1e+06"),
        ("theta,score\n1.0,50\n1.1\n", 3, "1 values"),
        ("theta,score\n", 2, "no scored reach"),
        ("theta,score,failed\n1.0,,1\n", 2, "no scored reach"),
        ("theta,score,failed\n1.0,50,maybe\n", 2, "not 1/0"),
        ('theta,score\n1.0,50\n"1.1,50\n', 3, "not CSV"),
    ],
)
def test_a_bad_file_is_refused_with_its_line(text: str, line: int, words: str) -> None:
    with pytest.raises(RecordedFileError) as raised:
        recorded.parse(text)
    assert raised.value.line == line
    assert words in str(raised.value)
    assert str(raised.value).startswith(f"line {line}: ")


def test_more_reaches_than_a_file_may_hold_are_refused_at_the_first_line_too_many() -> None:
    text = "theta,score\n" + "1.0,50\n" * (recorded.MAX_REACHES + 1)
    with pytest.raises(RecordedFileError) as raised:
        recorded.parse(text)
    assert raised.value.line == recorded.MAX_REACHES + 2
    assert len(recorded.parse("theta,score\n" + "1.0,50\n" * recorded.MAX_REACHES)) == 1000


@pytest.mark.parametrize(
    ("body", "line", "words"),
    [
        (b"theta,score\n1.0,50\n\xff\xfe,1\n", 3, "not UTF-8"),
        (b"theta,score\n1.0,5\x000\n", 2, "NUL"),
        (b"theta,score\n1.0,50\n" + b"9" * recorded.MAX_BYTES, 3, "larger than"),
    ],
)
def test_decode_refuses_what_is_not_utf8_text(body: bytes, line: int, words: str) -> None:
    with pytest.raises(RecordedFileError) as raised:
        recorded.decode(body)
    assert raised.value.line == line
    assert words in str(raised.value)


def test_decode_takes_a_byte_order_mark() -> None:
    assert recorded.parse(recorded.decode(b"\xef\xbb\xbftheta,score\n1.0,50\n"))[0].score == 50.0


def test_replay_finds_the_optimum_of_a_recorded_session() -> None:
    reaches = recorded.parse(sweep_csv(theta_star=1.6))
    replayed = recorded.replay(reaches)
    result = recorded.assess(replayed)
    assert replayed.name == registry.DEFAULT
    assert abs(result.theta - 1.6) <= 0.1
    assert result.lower < 1.6 < result.upper
    assert result.applied_range == (1.0, 2.2)
    assert all(step is not None for step in replayed.steps)


def test_a_recorded_session_beyond_the_default_range_is_analysed_on_its_own_range() -> None:
    reaches = recorded.parse("theta,score\n1.0,50\n2.7,60\n2.8,61\n")
    assert recorded.safe_range(reaches) == task.SafeRange(task.THETA_MIN, 2.8, task.MAX_STEP)
    settings = recorded.replay(reaches).personalizer.settings
    assert (settings.theta_min, settings.theta_max) == (task.THETA_MIN, 2.8)
    assert settings.max_step == task.MAX_STEP
