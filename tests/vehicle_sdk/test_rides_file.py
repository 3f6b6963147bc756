"""The rides file: parsing, and what each poll reports as the booking agent rewrites it."""

import os

import pytest

from vehicle_sdk.rides_file import RidesChange, RidesFile, RidesFileError, parse_rides


def _rewrite(path, text):
    """As a booking agent should: a whole new file renamed over the old one."""
    fresh = path.with_suffix(".new")
    fresh.write_text(text)
    fresh.replace(path)


def test_parse_skips_comments_blank_lines_and_repeats_and_reports_bad_lines() -> None:
    rides, invalid = parse_rides("# booked\nride-1\n\n  ride-2  # pickup at 9\nride-1\nride/3\n" + "x" * 129 + "\n")
    assert rides == ["ride-1", "ride-2"]
    assert invalid == ["ride/3", "x" * 129]


def test_polls_report_added_and_removed_rides_and_nothing_when_unchanged(tmp_path) -> None:
    path = tmp_path / "rides.txt"
    path.write_text("ride-1\nride-2\n")
    rides = RidesFile(path)
    assert rides.poll() == RidesChange(added=("ride-1", "ride-2"))
    assert rides.poll() is None
    _rewrite(path, "ride-2\nride-3\n")
    assert rides.poll() == RidesChange(added=("ride-3",), removed=("ride-1",))
    assert rides.rides == ["ride-2", "ride-3"]
    _rewrite(path, "ride-3\nride-2\n")
    assert rides.poll() is None


def test_an_unreadable_file_keeps_the_rides_and_is_reported_once(tmp_path) -> None:
    path = tmp_path / "rides.txt"
    rides = RidesFile(path)
    missing = rides.poll()
    assert missing is not None and missing.error and not missing.added
    assert rides.poll() is None
    path.write_text("ride-1\n")
    assert rides.poll() == RidesChange(added=("ride-1",))
    path.unlink()
    gone = rides.poll()
    assert gone is not None and gone.error and rides.rides == ["ride-1"]
    path.write_bytes(b"\xff\xfe not text")
    assert rides.poll().error and rides.rides == ["ride-1"]
    _rewrite(path, "ride-1\n")
    assert rides.poll() is None


def test_the_first_poll_must_read_the_file(tmp_path) -> None:
    not_text = tmp_path / "rides.bin"
    not_text.write_bytes(b"\xff\xfe ride-1\n")
    for path, reason in ((tmp_path / "missing.txt", "No such file or directory"), (tmp_path, "Is a directory"),
                         (not_text, "not UTF-8 text")):
        with pytest.raises(RidesFileError) as raised:
            RidesFile(path).first_poll()
        assert str(raised.value) == f"cannot read rides file {path}: {reason}"
    path = tmp_path / "rides.txt"
    path.write_text("ride-1\n# later\n")
    rides = RidesFile(path)
    assert rides.first_poll() == RidesChange(added=("ride-1",))
    path.write_text("# none yet\n")
    assert RidesFile(path).first_poll() is None


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads any file")
def test_an_unreadable_first_file_is_an_error(tmp_path) -> None:
    path = tmp_path / "rides.txt"
    path.write_text("ride-1\n")
    path.chmod(0)
    with pytest.raises(RidesFileError, match="Permission denied"):
        RidesFile(path).first_poll()
