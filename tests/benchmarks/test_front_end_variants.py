"""benchmarks/front_end_variants.py: the true-ids variant keeps the detector's boxes and gives them people's ids."""

from __future__ import annotations

import numpy as np
from vehicle_sdk.perception.types import Detections

from .scripts import benchmark

front_end_variants = benchmark("front_end_variants")


def test_detector_boxes_take_the_identity_they_cover_and_false_positives_go():
    people = {0: Detections(np.array([[10.0, 10, 30, 70], [100, 10, 120, 70]]), np.ones(2), np.array([4, 9]))}
    jittered = np.array([[101.0, 12, 121, 71], [300, 300, 320, 360], [11, 9, 31, 68]])
    found = {0: Detections(jittered, np.array([0.8, 0.6, 0.7]), np.full(3, -1)),
             1: Detections(jittered[:1], np.array([0.9]), np.full(1, -1))}
    out = front_end_variants.with_true_ids(found, people)
    assert list(out) == [0]  # frame 1 has no identity boxes: nobody to name
    assert sorted(zip(out[0].track_id.tolist(), out[0].xyxy_px[:, 0].tolist())) == [(4, 11.0), (9, 101.0)]
    np.testing.assert_allclose(sorted(out[0].confidence.tolist()), [0.7, 0.8])
