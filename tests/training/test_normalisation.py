from dataclasses import replace

import numpy as np

from vehicle_sdk.normalisation import BODY_HEIGHT_RULE, PIXEL_RULE

from training.normalisation import Normalisation


def test_fit_under_the_body_height_rule_measures_flow_in_box_heights(synthetic_windows):
    windows = synthetic_windows(count=4)
    pixels = Normalisation.fit(windows, PIXEL_RULE)
    doubled = replace(windows, flow_px=windows.flow_px * 2, shoulders_px=windows.shoulders_px * 2,
                      box_size_px=windows.box_size_px * 2)
    body = Normalisation.fit(windows, BODY_HEIGHT_RULE)
    # Seen twice as near, the pixel divisors double and the body-height ones do not move.
    np.testing.assert_allclose(Normalisation.fit(doubled, PIXEL_RULE).flow_px, np.multiply(pixels.flow_px, 2), rtol=1e-5)
    np.testing.assert_allclose(Normalisation.fit(doubled, BODY_HEIGHT_RULE).flow_px, body.flow_px, rtol=1e-5)
    np.testing.assert_allclose(Normalisation.fit(doubled, BODY_HEIGHT_RULE).shoulders_px, body.shoulders_px, rtol=1e-5)
    assert body.imu == pixels.imu and body.box_size_px == pixels.box_size_px


def test_rule_travels_in_json_and_older_checkpoints_read_as_pixels(synthetic_windows):
    windows = synthetic_windows(count=2)
    fitted = Normalisation.fit(windows)
    assert fitted.rule == BODY_HEIGHT_RULE
    assert Normalisation.from_json(fitted.to_json()) == fitted
    older = {k: v for k, v in fitted.to_json().items() if k != "rule"}
    assert Normalisation.from_json(older).rule == PIXEL_RULE
