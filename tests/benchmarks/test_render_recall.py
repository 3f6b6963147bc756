"""benchmarks/render_recall.py: one-to-one matching and recall by box height (no models or videos needed)."""

from __future__ import annotations

import numpy as np

from .scripts import benchmark

render_recall = benchmark("render_recall")


def test_match_is_one_to_one_at_iou_half() -> None:
    truth = np.array([[0, 0, 10, 20], [100, 100, 110, 120], [200, 0, 210, 20]], float)
    # two detections on the first person (only one may count), one shifted off the second (IoU < 0.5)
    found = np.array([[0, 0, 10, 20], [0, 1, 10, 21], [106, 100, 116, 120]], float)
    truth_hit, found_hit = render_recall.match(found, truth)
    assert truth_hit.tolist() == [True, False, False]
    assert found_hit.tolist() == [True, False, False]


def test_match_handles_empty_sides() -> None:
    truth_hit, found_hit = render_recall.match(np.zeros((0, 4)), np.array([[0, 0, 1, 1]], float))
    assert truth_hit.tolist() == [False] and found_hit.tolist() == []


def test_binned_recall_uses_half_open_bins() -> None:
    heights = np.array([10, 39.9, 40, 79, 80, 500])
    hit = np.array([True, False, True, True, False, True])
    bins = render_recall.binned_recall(heights, hit, (40.0, 80.0, 160.0, 320.0))
    assert [b["bin"] for b in bins] == ["<40", "40–80", "80–160", "160–320", "≥320"]
    assert [(b["found"], b["truth"]) for b in bins] == [(1, 2), (2, 2), (0, 1), (0, 0), (1, 1)]
    assert bins[0]["recall"] == 0.5 and bins[3]["recall"] is None


def test_tally_bins_in_detector_input_pixels() -> None:
    tally = render_recall.Tally()
    truth = np.array([[0, 0, 50, 200]], float)
    tally.add(truth, {"movenet": truth, "yolo": np.zeros((0, 4))}, (1280, 720))
    summary = tally.summary()
    assert tally.input_heights == [200 * 256 / 1280]
    assert summary["movenet"]["recall"] == 1.0 and summary["yolo"]["recall"] == 0.0
    assert summary["yolo"]["precision"] is None
