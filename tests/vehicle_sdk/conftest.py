"""Fixtures shared by the vehicle SDK's tests: a tiny pair of real ONNX encoders with a valid model card."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest

from vehicle_sdk.encoders import ALL_STEPS_DISTANCE, CARD_FORMAT, NORMALISATION_RULE, VISUAL_REDUCTION, write_card

HIDDEN = 4


def _tiny_encoders(folder: Path, seed: int) -> dict[str, Path]:
    """Linear encoders written with onnx.helper: imu [B, 450, 6] → [B, 150, H] (3 samples per step, one
    matrix), visual (flow ‖ shoulders ‖ box) [B, T, 8] → [B, T, H]. Real graphs onnxruntime runs."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    rng = np.random.default_rng(seed)
    imu_weight = rng.normal(size=(18, HIDDEN)).astype(np.float32)
    visual_weight = rng.normal(size=(8, HIDDEN)).astype(np.float32)
    imu_graph = helper.make_graph(
        [helper.make_node("Reshape", ["imu", "shape"], ["grouped"]),
         helper.make_node("MatMul", ["grouped", "w"], ["embedding"])],
        "imu_encoder",
        [helper.make_tensor_value_info("imu", TensorProto.FLOAT, ["batch", 450, 6])],
        [helper.make_tensor_value_info("embedding", TensorProto.FLOAT, ["batch", 150, HIDDEN])],
        [numpy_helper.from_array(np.array([0, 150, 18], np.int64), "shape"), numpy_helper.from_array(imu_weight, "w")],
    )
    visual_graph = helper.make_graph(
        [helper.make_node("Concat", ["flow", "shoulders", "box_size"], ["joined"], axis=2),
         helper.make_node("MatMul", ["joined", "w"], ["embedding"])],
        "visual_encoder",
        [helper.make_tensor_value_info("flow", TensorProto.FLOAT, ["batch", "steps", 2]),
         helper.make_tensor_value_info("shoulders", TensorProto.FLOAT, ["batch", "steps", 4]),
         helper.make_tensor_value_info("box_size", TensorProto.FLOAT, ["batch", "steps", 2])],
        [helper.make_tensor_value_info("embedding", TensorProto.FLOAT, ["batch", "steps", HIDDEN])],
        [numpy_helper.from_array(visual_weight, "w")],
    )
    paths = {}
    for name, graph in (("imu_encoder", imu_graph), ("visual_encoder", visual_graph)):
        model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
        model.ir_version = 8
        for precision, file_name in (("fp32", f"{name}.onnx"), ("int8", f"{name}.int8.onnx")):
            path = folder / file_name
            onnx.save(model, str(path))
            paths[f"{name}/{precision}"] = path
    return paths


def make_card(paths: dict[str, Path]) -> dict:
    """A complete card for ``paths`` (simulated training, made-up accuracy)."""
    return {
        "format": CARD_FORMAT,
        "created_utc": "2026-12-13T00:00:00+00:00",
        "files": {
            "imu_encoder": {"fp32": "imu_encoder.onnx", "int8": "imu_encoder.int8.onnx"},
            "visual_encoder": {"fp32": "visual_encoder.onnx", "int8": "visual_encoder.int8.onnx"},
            "sha256": {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in paths.values()},
        },
        "default_precision": "int8",
        "inputs": {},
        "outputs": {"embedding": ["batch", 150, HIDDEN]},
        "window": {"frames": 150, "stride_frames": 20, "fps": 30.0, "imu_rate_hz": 100.0, "imu_samples": 450,
                   "low_motion_std_mps2": 0.02, "min_track_frames": 30},
        "normalisation": {"rule": NORMALISATION_RULE, "imu": [2.0] * 6, "flow_px": [1.0, 0.5],
                          "shoulders_px": [10.0] * 4, "box_size_px": [100.0, 40.0]},
        "encoder": {"hidden_size": HIDDEN, "embedding_shape": [150, HIDDEN], "alpha": 0.5, "beta": 0.2},
        "matching": {"distance": ALL_STEPS_DISTANCE, "visual_reduction": VISUAL_REDUCTION, "margin_kappa": 1.0},
        "training": {"data": "none: a test fixture", "simulated": True, "commit": "test"},
        "accuracy": {"fp32": {}, "int8": {}},
    }


@pytest.fixture
def tiny_models(tmp_path: Path) -> Path:
    """A models folder with tiny linear ONNX encoders and their valid card."""
    folder = tmp_path / "models"
    folder.mkdir()
    write_card(make_card(_tiny_encoders(folder, seed=0)), folder)
    return folder
