import json

import numpy as np
import onnx
import pytest
from onnx import numpy_helper

from vehicle_sdk.encoders import (IN_VIEW_DISTANCE, Encoders, ModelCardError, ModelsMissingError, embedding_distance,
                                  in_view_steps, read_card)
from vehicle_sdk.features import TrackWindow
from vehicle_sdk.normalisation import PIXEL_RULE


def _weight(path):
    return next(numpy_helper.to_array(t) for t in onnx.load(str(path)).graph.initializer if t.name == "w")


def _track(track_id, superpixels, rng):
    return TrackWindow(0, track_id, rng.normal(size=(superpixels, 150, 2)).astype(np.float32),
                       rng.uniform(20, 100, size=(150, 2)).astype(np.float32),
                       rng.normal(size=(150, 4)).astype(np.float32), np.ones(150, bool),
                       np.arange(superpixels))


def test_imu_is_normalised_by_the_card_and_embedded(tiny_models):
    encoders = Encoders.load(tiny_models)
    imu = np.random.default_rng(1).normal(size=(450, 6)).astype(np.float32)
    expected = (imu / 2.0).reshape(150, 18) @ _weight(tiny_models / "imu_encoder.int8.onnx")
    np.testing.assert_allclose(encoders.embed_imu(imu), expected, rtol=1e-5, atol=1e-5)
    assert encoders.embed_imu(np.stack([imu, imu])).shape == (2, 150, 4)
    with pytest.raises(ValueError):
        encoders.embed_imu(np.zeros((300, 6)))


def test_track_embedding_is_the_mean_over_its_superpixels_in_box_heights(tiny_models):
    encoders = Encoders.load(tiny_models)
    rng = np.random.default_rng(2)
    track = _track(7, 3, rng)
    weight = _weight(tiny_models / "visual_encoder.int8.onnx")
    height = track.b[:, :1]
    rows = [np.hstack([track.v[i] / height / [1.0, 0.5], track.k / height / 10.0, track.b / [100.0, 40.0]]) @ weight
            for i in range(3)]
    np.testing.assert_allclose(encoders.embed_tracks([track])[0], np.mean(rows, axis=0), rtol=1e-4, atol=1e-4)


def test_a_card_in_pixels_is_still_applied_in_pixels(tiny_models):
    card = json.loads((tiny_models / "model_card.json").read_text())
    card["normalisation"]["rule"] = PIXEL_RULE
    (tiny_models / "model_card.json").write_text(json.dumps(card))
    encoders = Encoders.load(tiny_models)
    track = _track(7, 2, np.random.default_rng(2))
    weight = _weight(tiny_models / "visual_encoder.int8.onnx")
    rows = [np.hstack([track.v[i] / [1.0, 0.5], track.k / 10.0, track.b / [100.0, 40.0]]) @ weight for i in range(2)]
    np.testing.assert_allclose(encoders.embed_tracks([track])[0], np.mean(rows, axis=0), rtol=1e-4, atol=1e-4)


def test_distances_follow_the_card_rule_and_skip_tracks_without_superpixels(tiny_models):
    encoders = Encoders.load(tiny_models)
    rng = np.random.default_rng(3)
    imu = rng.normal(size=(450, 6)).astype(np.float32)
    tracks = [_track(1, 2, rng), _track(2, 0, rng), _track(3, 5, rng)]
    distances = encoders.distances(imu, tracks)
    assert set(distances) == {1, 3}
    embedded = encoders.embed_tracks([tracks[0]])[0]
    gap = encoders.embed_imu(imu) - embedded
    assert distances[1] == pytest.approx(np.sqrt((gap**2).sum(-1).mean()), rel=1e-5)
    assert encoders.distances(imu, [tracks[1]]) == {}


def test_an_in_view_card_scores_each_track_on_the_steps_it_is_in_view(tiny_models):
    card = json.loads((tiny_models / "model_card.json").read_text())
    card["matching"]["distance"] = IN_VIEW_DISTANCE
    (tiny_models / "model_card.json").write_text(json.dumps(card))
    encoders = Encoders.load(tiny_models)
    rng = np.random.default_rng(4)
    imu = rng.normal(size=(450, 6)).astype(np.float32)
    track = _track(1, 2, rng)
    track.b[100:] = 0.0  # left the view at frame 100: the feature contract's zeros
    gap = encoders.embed_imu(imu) - encoders.embed_tracks([track])[0]
    assert encoders.distances(imu, [track])[1] == pytest.approx(np.sqrt((gap[:100] ** 2).sum(-1).mean()), rel=1e-5)
    np.testing.assert_array_equal(in_view_steps(track.b), np.arange(150) < 100)


def test_embedding_distance_broadcasts_over_candidates():
    a = np.zeros((5, 3))
    b = np.stack([np.zeros((5, 3)), np.ones((5, 3))])
    np.testing.assert_allclose(embedding_distance(a, b), [1e-6, np.sqrt(3)], atol=1e-6)


def test_fp32_is_an_option(tiny_models):
    assert Encoders.load(tiny_models, precision="fp32").precision == "fp32"
    with pytest.raises(ModelCardError):
        Encoders.load(tiny_models, precision="fp16")


def test_missing_models_are_a_typed_error(tmp_path, tiny_models):
    with pytest.raises(ModelsMissingError):
        Encoders.load(tmp_path / "nothing-here")
    (tiny_models / "visual_encoder.int8.onnx").unlink()
    with pytest.raises(ModelsMissingError):
        Encoders.load(tiny_models)


def test_a_file_from_another_export_is_refused(tiny_models):
    path = tiny_models / "imu_encoder.int8.onnx"
    path.write_bytes(path.read_bytes() + b"\0")
    with pytest.raises(ModelCardError, match="sha256"):
        Encoders.load(tiny_models)


@pytest.mark.parametrize(
    "change",
    [
        lambda c: c.update(format="other/1"),
        lambda c: c["window"].pop("imu_samples"),
        lambda c: c["matching"].update(distance="cosine"),
        lambda c: c["normalisation"].update(imu=[1.0, 0.0, 1.0, 1.0, 1.0, 1.0]),
        lambda c: c["normalisation"].update(flow_px=[1.0]),
        lambda c: c["normalisation"].update(rule="input * 2"),
        lambda c: c.update(default_precision="fp16"),
    ],
)
def test_bad_cards_are_refused_by_name(tiny_models, change):
    card = json.loads((tiny_models / "model_card.json").read_text())
    change(card)
    (tiny_models / "model_card.json").write_text(json.dumps(card))
    with pytest.raises(ModelCardError):
        read_card(tiny_models)


def test_a_card_that_is_not_json_is_a_card_error(tiny_models):
    (tiny_models / "model_card.json").write_text("{not json")
    with pytest.raises(ModelCardError):
        read_card(tiny_models)


def test_rows_are_summed_by_owner_whatever_their_order():
    from vehicle_sdk.encoders import sums_by_owner

    rng = np.random.default_rng(0)
    values = rng.normal(size=(9, 3, 2)).astype(np.float32)
    owner = np.array([4, 1, 4, 0, 1, 4, 0, 0, 4])
    present, sums = sums_by_owner(values, owner)
    assert present.tolist() == [0, 1, 4] and sums.dtype == np.float64
    for index, track in enumerate(present):
        np.testing.assert_allclose(sums[index], values[owner == track].sum(axis=0, dtype=np.float64), rtol=1e-12)
    present, sums = sums_by_owner(values[:0], owner[:0])
    assert present.shape == (0,) and sums.shape == (0, 3, 2)


def test_card_rules_are_short_ids_and_an_older_cards_sentences_read_as_them(tiny_models):
    from vehicle_sdk.encoders import ALL_STEPS_DISTANCE, CARD_NAME, RULE_TEXT, VISUAL_REDUCTION, rule_id
    from vehicle_sdk.normalisation import RULE_TEXT as NORMALISATION_TEXT
    from vehicle_sdk.normalisation import normalisation_rule_id

    assert all(len(known) <= 20 and known.endswith("/1") for known in [*RULE_TEXT, *NORMALISATION_TEXT])
    path = tiny_models / CARD_NAME
    card = json.loads(path.read_text())
    assert card["matching"]["distance"] == ALL_STEPS_DISTANCE  # what a card holds now: the id
    card["matching"]["distance"] = RULE_TEXT[IN_VIEW_DISTANCE]  # an older card: the sentence
    card["matching"]["visual_reduction"] = RULE_TEXT[VISUAL_REDUCTION]
    card["normalisation"]["rule"] = NORMALISATION_TEXT[card["normalisation"]["rule"]]
    path.write_text(json.dumps(card))
    encoders = Encoders.load(tiny_models)
    assert encoders.in_view_distance and rule_id(card["matching"]["distance"]) == IN_VIEW_DISTANCE
    assert encoders.scales.rule == normalisation_rule_id(card["normalisation"]["rule"])
    with pytest.raises(ValueError):
        normalisation_rule_id("divide by something")


def _sum_graph_bytes(weights):
    """flow @ w_f + shoulders @ w_s + box @ w_b: the shape of the trained visual encoder's sum, linear."""
    from onnx import TensorProto, helper

    graph = helper.make_graph(
        [helper.make_node("MatMul", ["flow", "wf"], ["f"]), helper.make_node("MatMul", ["shoulders", "ws"], ["s"]),
         helper.make_node("MatMul", ["box_size", "wb"], ["b"]), helper.make_node("Mul", ["s", "half"], ["s2"]),
         helper.make_node("Add", ["f", "s2"], ["fs"]), helper.make_node("Add", ["fs", "b"], ["embedding"])],
        "visual_encoder",
        [helper.make_tensor_value_info("flow", TensorProto.FLOAT, ["batch", "steps", 2]),
         helper.make_tensor_value_info("shoulders", TensorProto.FLOAT, ["batch", "steps", 4]),
         helper.make_tensor_value_info("box_size", TensorProto.FLOAT, ["batch", "steps", 2])],
        [helper.make_tensor_value_info("embedding", TensorProto.FLOAT, ["batch", "steps", 3])],
        [numpy_helper.from_array(weights[0], "wf"), numpy_helper.from_array(weights[1], "ws"),
         numpy_helper.from_array(weights[2], "wb"), numpy_helper.from_array(np.float32(0.5), "half")])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    return model.SerializeToString()


def test_the_visual_graph_splits_into_its_flow_and_body_parts():
    import onnxruntime as ort

    from vehicle_sdk.encoder_graphs import split_visual_encoder

    rng = np.random.default_rng(3)
    weights = [rng.normal(size=(n, 3)).astype(np.float32) for n in (2, 4, 2)]
    flow_graph, body_graph = split_visual_encoder(_sum_graph_bytes(weights))
    flow, shoulders, box = (rng.normal(size=(2, 5, n)).astype(np.float32) for n in (2, 4, 2))
    flow_part = ort.InferenceSession(flow_graph).run(None, {"flow": flow})[0]
    body_part = ort.InferenceSession(body_graph).run(None, {"shoulders": shoulders[:1], "box_size": box[:1]})[0]
    np.testing.assert_allclose(flow_part, flow @ weights[0], rtol=1e-5)
    np.testing.assert_allclose(body_part[0], 0.5 * shoulders[0] @ weights[1] + box[0] @ weights[2], rtol=1e-5)


def test_a_visual_graph_that_mixes_its_inputs_is_run_whole(tiny_models):
    from vehicle_sdk.encoder_graphs import GraphSplitError, split_visual_encoder

    with pytest.raises(GraphSplitError):
        split_visual_encoder((tiny_models / "visual_encoder.onnx").read_bytes())
    assert not Encoders.load(tiny_models).sessions.split


def test_every_phone_of_a_window_gets_the_distances_it_would_get_alone(tiny_models):
    encoders = Encoders.load(tiny_models)
    rng = np.random.default_rng(4)
    tracks = [_track(1, 2, rng), _track(2, 3, rng)]
    imu = {name: rng.normal(size=(450, 6)).astype(np.float32) for name in ("a", "b", "c")}
    together = encoders.distances_by_phone(imu, tracks)
    for name, samples in imu.items():
        assert together[name] == pytest.approx(encoders.distances(samples, tracks), rel=1e-6)
    assert encoders.distances_by_phone({}, tracks) == {}
