import pytest

from vehicle_sdk.show_requests_file import (RecordedShowRequest, ShowRequestsFormatError, read_show_requests,
                                            write_show_requests)


def test_requests_round_trip_and_a_folder_without_the_file_had_none(tmp_path):
    requests = [RecordedShowRequest("phone2", 1, 1_796_000_000_000_000_000, (0, 921, 2577)),
                RecordedShowRequest("phone2", 2, 1_796_000_010_000_000_000, (0, 700, 1500, 3100), "shake")]
    write_show_requests(tmp_path, requests)
    assert read_show_requests(tmp_path) == requests
    assert read_show_requests(tmp_path / "elsewhere") == []


@pytest.mark.parametrize("line", [
    '{"device": "phone2", "sequence": 1, "start_utc_ns": 5, "beats_ms": [100, 900]}',  # does not start at 0
    '{"device": "phone2", "sequence": 1, "start_utc_ns": 5, "beats_ms": [0, 900, 900]}',  # does not rise
    '{"device": "phone2", "sequence": 0, "start_utc_ns": 5, "beats_ms": [0, 900]}',
    '{"device": "phone2", "sequence": 1, "start_utc_ns": 5, "beats_ms": [0, 900], "kind": "dance"}',
    '{"device": "phone2", "sequence": 1}',
    'not json',
])
def test_a_bad_line_is_a_typed_error_naming_the_line(tmp_path, line):
    (tmp_path / "requests.jsonl").write_text('{"device": "p", "sequence": 1, "start_utc_ns": 5, "beats_ms": [0]}\n'
                                             + line + "\n")
    with pytest.raises(ShowRequestsFormatError, match="requests.jsonl:2"):
        read_show_requests(tmp_path)
