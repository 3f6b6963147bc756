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
