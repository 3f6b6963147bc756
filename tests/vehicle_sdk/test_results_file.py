import json

import pytest

from vehicle_sdk.matching import Decision
from vehicle_sdk.results_file import ResultsFormatError, WindowResult, read_results, write_results


def _result(**overrides) -> WindowResult:
    fields = dict(
        device="phone_0", window_start_frame=20, window_end_frame=169, decision=Decision.MATCH, track_id=3,
        box_px=(10.0, 20.0, 30.0, 80.0), confidence=0.9, distances={3: 0.2, 5: 1.1}, overlaps={3: 0.0, 5: 0.4},
        acceleration_std_mps2=0.35,
    )
    fields.update(overrides)
    return WindowResult(**fields)


def test_lines_round_trip_in_the_design_format(tmp_path) -> None:
    path = tmp_path / "results.jsonl"
    results = [_result(), _result(decision=Decision.NOT_VISIBLE, track_id=None, box_px=None, distances={}, overlaps={})]
    assert write_results(path, results) == 2
    first = json.loads(path.read_text().splitlines()[0])
    assert set(first) == {"device", "window_start_frame", "window_end_frame", "decision", "track_id", "box", "confidence",
                          "distances", "overlap_iou", "acceleration_std_mps2"}
    assert first["distances"] == {"3": 0.2, "5": 1.1} and first["overlap_iou"] == {"3": 0.0, "5": 0.4}
    assert first["acceleration_std_mps2"] == 0.35
    assert read_results(path) == results


def test_a_fused_line_keeps_both_methods_distances(tmp_path) -> None:
    path = tmp_path / "results.jsonl"
    fused = _result(distances={3: 1.5, 5: 4.0}, learned_distances={3: 0.2, 5: 1.1}, physics_distances={3: 0.3, 5: 0.9})
    write_results(path, [fused])
    line = json.loads(path.read_text())
    assert line["learned_distances"] == {"3": 0.2, "5": 1.1} and line["physics_distances"] == {"3": 0.3, "5": 0.9}
    assert read_results(path) == [fused]
    del line["physics_distances"]
    with pytest.raises(ResultsFormatError, match="same tracks"):
        WindowResult.from_json(line)


def test_lines_without_overlaps_read_as_none(tmp_path) -> None:
    document = _result().to_json()
    del document["overlap_iou"]
    assert WindowResult.from_json(document).overlaps == {}


def test_lines_without_the_phone_motion_read_as_not_known() -> None:
    document = _result().to_json()
    del document["acceleration_std_mps2"]
    assert WindowResult.from_json(document).acceleration_std_mps2 is None


@pytest.mark.parametrize("value", [-0.1, float("nan"), "fast"])
def test_a_bad_phone_motion_is_a_format_error(value) -> None:
    with pytest.raises(ResultsFormatError):
        WindowResult.from_json({**_result().to_json(), "acceleration_std_mps2": value})


@pytest.mark.parametrize(
    "line",
    ["not json", "{}", '{"device": "a", "window_start_frame": 0, "window_end_frame": 1, "decision": "maybe", '
     '"track_id": 1, "box": null, "confidence": 0.5, "distances": {}}'],
)
def test_bad_lines_are_named_with_their_number(tmp_path, line) -> None:
    path = tmp_path / "results.jsonl"
    path.write_text(json.dumps(_result().to_json()) + "\n" + line + "\n")
    with pytest.raises(ResultsFormatError, match=":2:"):
        read_results(path)
