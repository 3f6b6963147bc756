"""One way to open an onnxruntime session for the perception models: CPU, a fixed number of threads."""

from __future__ import annotations

from pathlib import Path

import onnxruntime as ort


def open_session(model_path: Path, threads: int = 1) -> ort.InferenceSession:
    """A CPU session on ``model_path`` using ``threads`` intra-op threads (1 = the one-core budget)."""
    options = ort.SessionOptions()
    options.intra_op_num_threads = threads
    options.inter_op_num_threads = 1
    options.log_severity_level = 3
    return ort.InferenceSession(str(model_path), options, providers=["CPUExecutionProvider"])
