"""ONNX export (fp32), int8 dynamic quantisation and the model card.

The TorchScript-based exporter is used because it writes ``nn.LSTM`` as one ONNX ``LSTM`` node,
which onnxruntime's dynamic quantisation turns into ``DynamicQuantizeLSTM`` (int8 weights); the
batch and step axes stay dynamic so one file serves any number of people and window length.
"""

from __future__ import annotations

import hashlib
import logging
import subprocess
import warnings
from datetime import datetime, timezone
from pathlib import Path

import torch

from vehicle_sdk import encoders as runtime

from training.embedding import OnnxEncoders, TorchEncoders, candidate_distances, embed_windows
from training.evaluation import score
from training.train import Checkpoint
from training.windows import WindowSet

IMU_FP32 = "imu_encoder.onnx"
IMU_INT8 = "imu_encoder.int8.onnx"
VISUAL_FP32 = "visual_encoder.onnx"
VISUAL_INT8 = "visual_encoder.int8.onnx"
OPSET = 17


def export_onnx(checkpoint: Checkpoint, folder: Path) -> dict[str, Path]:
    """Write both encoders as fp32 ONNX and int8 (dynamic quantisation, :func:`quantise`) into ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    frames = checkpoint.window.frames
    imu = torch.zeros(1, checkpoint.window.imu_samples, 6)
    visual = (torch.zeros(1, frames, 2), torch.zeros(1, frames, 4), torch.zeros(1, frames, 2))
    steps = {0: "batch", 1: "steps"}
    paths = {name: folder / name for name in (IMU_FP32, IMU_INT8, VISUAL_FP32, VISUAL_INT8)}
    with warnings.catch_warnings():
        # The exporter warns that LSTMs exported with a batch above 1 may not run at other batch
        # sizes; these are exported with batch 1 and their initial state built from the input.
        warnings.simplefilter("ignore")
        torch.onnx.export(checkpoint.imu_encoder.eval(), (imu,), paths[IMU_FP32], input_names=["imu"],
                          output_names=["embedding"], dynamic_axes={"imu": steps, "embedding": steps},
                          opset_version=OPSET, dynamo=False)
        torch.onnx.export(checkpoint.visual_encoder.eval(), visual, paths[VISUAL_FP32],
                          input_names=["flow", "shoulders", "box_size"], output_names=["embedding"],
                          dynamic_axes={"flow": steps, "shoulders": steps, "box_size": steps, "embedding": steps},
                          opset_version=OPSET, dynamo=False)
    quantise(paths[IMU_FP32], paths[IMU_INT8])
    quantise(paths[VISUAL_FP32], paths[VISUAL_INT8])
    return paths


# How the int8 files are made. "dynamic" is what export writes: int8 weights, LSTM → DynamicQuantizeLSTM,
# Conv → ConvInteger. The others are kept for benchmarks/engine_latency.py, which measured them against it
# (BENCHMARKS.md, "Engine cost per window"): onnxruntime's static QDQ leaves every LSTM in fp32 (LSTM is no
# QDQ operator there) and only quantises the Conv and the sums after the LSTMs, so it is no faster and less exact.
QUANTISATIONS = ("dynamic", "dynamic-per-channel", "static-qdq")


def quantise(fp32: Path, int8: Path, method: str = "dynamic", calibration=None) -> Path:
    """Write ``int8`` from ``fp32`` by ``method`` (:data:`QUANTISATIONS`).

    ``calibration`` (static only) is an iterable of feed dicts (input name → float32 array), real window
    inputs already normalised as the encoder sees them; the activations' ranges come from them (MinMax),
    the weights per channel.
    """
    from onnxruntime.quantization import (CalibrationDataReader, QuantFormat, QuantType, quantize_dynamic,
                                          quantize_static)

    if method not in QUANTISATIONS:
        raise ValueError(f"quantisation must be one of {QUANTISATIONS}, got {method!r}")
    quantiser_log = logging.getLogger()
    level = quantiser_log.level
    quantiser_log.setLevel(logging.ERROR)  # the quantiser's advice to pre-process does not apply here
    try:
        if method == "static-qdq":
            if calibration is None:
                raise ValueError("static quantisation needs calibration inputs")

            class Reader(CalibrationDataReader):
                def __init__(self) -> None:
                    self.feeds = iter(calibration)

                def get_next(self):
                    return next(self.feeds, None)

            quantize_static(fp32, int8, Reader(), quant_format=QuantFormat.QDQ, per_channel=True,
                            weight_type=QuantType.QInt8, activation_type=QuantType.QUInt8)
        else:
            quantize_dynamic(fp32, int8, weight_type=QuantType.QInt8, per_channel=method == "dynamic-per-channel")
    finally:
        quantiser_log.setLevel(level)
    return int8


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def git_commit(repo: Path) -> str:
    """The repository's HEAD commit, with "+dirty" when tracked files differ; "unknown" outside git."""
    try:
        head = subprocess.run(["git", "-C", str(repo), "rev-parse", "HEAD"], capture_output=True, text=True, check=True)
        dirty = subprocess.run(["git", "-C", str(repo), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, check=True)
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")


def build_card(checkpoint: Checkpoint, paths: dict[str, Path], accuracy: dict[str, object], training: dict[str, object]) -> dict:
    """The model card for exported files, their measured accuracy and where the training came from."""
    window = checkpoint.window
    hidden = checkpoint.encoder.hidden_size
    return {
        "format": runtime.CARD_FORMAT,
        "created_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "files": {
            "imu_encoder": {"fp32": IMU_FP32, "int8": IMU_INT8},
            "visual_encoder": {"fp32": VISUAL_FP32, "int8": VISUAL_INT8},
            "sha256": {name: _sha256(path) for name, path in ((p.name, p) for p in paths.values())},
        },
        "default_precision": "int8",
        "inputs": {
            "imu_encoder": {"imu": ["batch", window.imu_samples, 6]},
            "visual_encoder": {"flow": ["batch", window.frames, 2], "shoulders": ["batch", window.frames, 4],
                               "box_size": ["batch", window.frames, 2]},
            "channels": {
                "imu": ["a_x_mps2", "a_y_mps2", "a_z_mps2", "w_x_radps", "w_y_radps", "w_z_radps"],
                "flow": ["dx_px_per_frame", "dy_px_per_frame"],
                "shoulders": ["ls_x_px", "ls_y_px", "rs_x_px", "rs_y_px"],
                "box_size": ["height_px", "width_px"],
            },
            "note": "one visual row per temporal superpixel; its person's shoulders and box size repeated per row",
        },
        "outputs": {"embedding": ["batch", window.frames, hidden]},
        "window": {
            **window.to_card(),
            "imu_low_pass": "as the phone's pipeline (shared_proto.imu.pipeline)",
            "max_gap_frames": "as vehicle_sdk.features.FeatureOptions",
        },
        "normalisation": checkpoint.normalisation.to_json(),
        "encoder": {
            "hidden_size": hidden,
            "imu_conv_channels": checkpoint.encoder.imu_conv_channels,
            "embedding_shape": [window.frames, hidden],
            "alpha": checkpoint.encoder.alpha,
            "beta": checkpoint.encoder.beta,
            "imu_magnitudes": checkpoint.encoder.imu_magnitudes,
        },
        "matching": {
            "distance": checkpoint.distance_rule,
            "visual_reduction": runtime.VISUAL_REDUCTION,
            "margin_kappa": checkpoint.train.margin_kappa,
        },
        "training": training,
        "accuracy": accuracy,
    }


def measure(paths: dict[str, Path], checkpoint: Checkpoint, windows: WindowSet) -> dict[str, dict]:
    """Accuracy tables of torch, ONNX fp32 and ONNX int8 on the same windows."""
    results = {}
    backends = {
        "torch": TorchEncoders(checkpoint.imu_encoder, checkpoint.visual_encoder),
        "fp32": OnnxEncoders(paths[IMU_FP32], paths[VISUAL_FP32]),
        "int8": OnnxEncoders(paths[IMU_INT8], paths[VISUAL_INT8]),
    }
    for name, encoders in backends.items():
        embeddings = embed_windows(encoders, windows, checkpoint.normalisation)
        results[name] = score(windows, candidate_distances(windows, embeddings, checkpoint.distance_rule)).to_json()
    return results


def export(checkpoint_path: Path, folder: Path, test_windows: WindowSet, training: dict[str, object]) -> dict:
    """Export, quantise, measure both precisions on ``test_windows`` and write the card.

    Returns the card.
    """
    checkpoint = Checkpoint.load(checkpoint_path)
    paths = export_onnx(checkpoint, folder)
    tables = measure(paths, checkpoint, test_windows)
    accuracy = {"split": "test", "simulated": True, "fp32": tables["fp32"], "int8": tables["int8"],
                "torch": tables["torch"]}
    card = build_card(checkpoint, paths, accuracy, training)
    runtime.write_card(card, folder)
    return card
