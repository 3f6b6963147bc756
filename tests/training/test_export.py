"""Parity: torch vs ONNX fp32 vs ONNX int8 on fixed inputs, and int8 accuracy near fp32."""

import numpy as np
import pytest

from vehicle_sdk import encoders as runtime

from training.embedding import OnnxEncoders, TorchEncoders, candidate_distances, embed_windows
from training.evaluation import score
from training.export import IMU_FP32, IMU_INT8, VISUAL_FP32, VISUAL_INT8, export
from training.train import Checkpoint


@pytest.fixture(scope="module")
def exported(trained, tmp_path_factory):
    result, test_windows = trained
    folder = tmp_path_factory.mktemp("models")
    card = export(result.checkpoint, folder, test_windows, {"data": "synthetic unit-test windows", "simulated": True, "commit": "test"})
    return folder, card, Checkpoint.load(result.checkpoint), test_windows


def _fixed_inputs(frames: int, batch: int = 5):
    rng = np.random.default_rng(42)
    return (
        rng.normal(size=(batch, 3 * frames, 6)).astype(np.float32),
        rng.normal(size=(batch, frames, 2)).astype(np.float32),
        rng.normal(size=(batch, frames, 4)).astype(np.float32),
        rng.normal(size=(batch, frames, 2)).astype(np.float32),
    )


def test_onnx_fp32_matches_torch_and_int8_stays_close(exported):
    folder, _, checkpoint, windows = exported
    imu, flow, shoulders, box = _fixed_inputs(windows.frames)
    reference = TorchEncoders(checkpoint.imu_encoder, checkpoint.visual_encoder)
    fp32 = OnnxEncoders(folder / IMU_FP32, folder / VISUAL_FP32)
    int8 = OnnxEncoders(folder / IMU_INT8, folder / VISUAL_INT8)
    for name, call in (("imu", lambda e: e.imu(imu)), ("visual", lambda e: e.visual(flow, shoulders, box))):
        expected = call(reference)
        np.testing.assert_allclose(call(fp32), expected, atol=1e-5, err_msg=name)
        quantised = call(int8)
        relative = np.linalg.norm(quantised - expected) / np.linalg.norm(expected)
        assert relative < 0.05, f"{name}: int8 off by {relative:.3f} of the embedding norm"


def test_batch_and_window_length_are_dynamic(exported):
    folder, _, _, windows = exported
    int8 = OnnxEncoders(folder / IMU_INT8, folder / VISUAL_INT8)
    imu, flow, shoulders, box = _fixed_inputs(windows.frames + 7, batch=3)
    assert int8.imu(imu).shape[:2] == (3, windows.frames + 7)
    assert int8.visual(flow, shoulders, box).shape[:2] == (3, windows.frames + 7)


def test_int8_accuracy_within_one_point_of_fp32(exported):
    folder, card, checkpoint, windows = exported
    tables = {}
    for precision, (imu_name, visual_name) in {"fp32": (IMU_FP32, VISUAL_FP32), "int8": (IMU_INT8, VISUAL_INT8)}.items():
        embeddings = embed_windows(OnnxEncoders(folder / imu_name, folder / visual_name), windows, checkpoint.normalisation)
        tables[precision] = score(windows, candidate_distances(windows, embeddings, checkpoint.distance_rule))
    assert abs(tables["int8"].pooled() - tables["fp32"].pooled()) <= 0.01
    assert card["accuracy"]["int8"]["pooled"] == pytest.approx(tables["int8"].pooled())


def test_card_has_what_the_runtime_needs(exported):
    folder, card, checkpoint, windows = exported
    assert runtime.read_card(folder) == card
    assert card["window"]["imu_samples"] == 3 * windows.frames
    assert card["encoder"]["embedding_shape"] == [windows.frames, 16]
    assert card["encoder"]["alpha"] == 0.5 and card["encoder"]["beta"] == 0.2
    assert card["encoder"]["imu_magnitudes"] is True
    assert card["matching"]["margin_kappa"] == checkpoint.train.margin_kappa
    assert card["matching"]["distance"] == runtime.IN_VIEW_DISTANCE
    assert len(card["normalisation"]["imu"]) == 6
    assert card["normalisation"]["rule"] == checkpoint.normalisation.rule == runtime.NORMALISATION_RULE
    for name in (IMU_FP32, IMU_INT8, VISUAL_FP32, VISUAL_INT8):
        assert (folder / name).exists() and name in card["files"]["sha256"]
    assert (folder / IMU_INT8).stat().st_size < (folder / IMU_FP32).stat().st_size


def test_the_vehicle_runtime_loads_the_export_and_gives_the_same_distances(exported):
    folder, card, checkpoint, windows = exported
    vehicle = runtime.Encoders.load(folder, precision="fp32")
    embeddings = embed_windows(OnnxEncoders(folder / IMU_FP32, folder / VISUAL_FP32), windows, checkpoint.normalisation)
    np.testing.assert_allclose(vehicle.embed_imu(windows.imu_window(0)), embeddings.imu[0], atol=1e-5)


def _tracks(frames: int, rng):
    from vehicle_sdk.features import TrackWindow

    return [TrackWindow(0, track_id, rng.normal(size=(rows, frames, 2)).astype(np.float32),
                        rng.uniform(20, 100, size=(frames, 2)).astype(np.float32),
                        rng.normal(size=(frames, 4)).astype(np.float32), np.ones(frames, bool), np.arange(rows))
            for track_id, rows in ((1, 3), (2, 5), (3, 1))]


@pytest.mark.parametrize("precision", ["fp32", "int8"])
def test_the_vehicle_runs_the_exported_visual_encoder_split_with_the_same_embeddings(exported, precision):
    """The flow part per superpixel row plus the body part once per person is the whole graph's track mean."""
    folder, _, _, windows = exported
    split = runtime.Encoders.load(folder, precision)
    assert split.sessions.split
    whole = runtime.Encoders(split.card, runtime.OnnxEncoders(
        folder / split.card["files"]["imu_encoder"][precision], folder / split.card["files"]["visual_encoder"][precision],
        split_visual=False), precision, folder)
    assert not whole.sessions.split
    tracks = _tracks(windows.frames, np.random.default_rng(5))
    np.testing.assert_allclose(split.embed_tracks(tracks), whole.embed_tracks(tracks), atol=1e-5)
    imu = np.random.default_rng(6).normal(size=(2, 3 * windows.frames, 6)).astype(np.float32)
    both = split.distances_by_phone({"a": imu[0], "b": imu[1]}, tracks)
    for phone, samples in zip("ab", imu):
        alone = whole.distances(samples, tracks)
        assert both[phone].keys() == alone.keys()
        np.testing.assert_allclose(list(both[phone].values()), list(alone.values()), rtol=1e-5)


def test_static_qdq_leaves_the_lstms_in_fp32(exported, tmp_path):
    """Why export keeps dynamic quantisation: onnxruntime's QDQ has no LSTM, so static int8 quantises only the
    Conv and the sums after the LSTMs (BENCHMARKS.md, engine cost per window)."""
    import onnx

    from training.export import quantise

    folder, _, _, windows = exported
    rng = np.random.default_rng(7)
    feeds = [{"flow": rng.normal(size=(4, windows.frames, 2)).astype(np.float32),
              "shoulders": rng.normal(size=(4, windows.frames, 4)).astype(np.float32),
              "box_size": rng.normal(size=(4, windows.frames, 2)).astype(np.float32)} for _ in range(2)]
    with pytest.raises(ValueError):
        quantise(folder / VISUAL_FP32, tmp_path / "static.onnx", "static-qdq")
    ops = [n.op_type for n in onnx.load(str(quantise(folder / VISUAL_FP32, tmp_path / "static.onnx", "static-qdq",
                                                     feeds))).graph.node]
    assert ops.count("LSTM") == 3 and "QuantizeLinear" in ops
    dynamic = [n.op_type for n in onnx.load(str(folder / VISUAL_INT8)).graph.node]
    assert dynamic.count("DynamicQuantizeLSTM") == 3 and "LSTM" not in dynamic
