"""Embedding every sample and candidate of a window set, by torch or by the exported ONNX files.

Both back-ends take the same normalised numpy inputs and return numpy embeddings [B, T, H], so the
evaluation (and the fp32 / int8 parity check) runs one code path over either. The ONNX back-end and
the distance are the vehicle SDK's own (:mod:`vehicle_sdk.encoders`), so accuracy is measured with
exactly what the vehicle runs.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Protocol

import numpy as np
import torch

from vehicle_sdk.encoders import (ALL_STEPS_DISTANCE, IN_VIEW_DISTANCE, OnnxEncoders, embedding_distance, in_view_steps,
                                  rule_id, sums_by_owner)

from training.models import ImuEncoder, VisualEncoder
from training.normalisation import Normalisation
from training.windows import WindowSet

# TrainConfig.distance's names for the vehicle SDK's distance rules.
DISTANCE_RULES_BY_NAME = {"all-steps": ALL_STEPS_DISTANCE, "in-view": IN_VIEW_DISTANCE}


class EncoderBackend(Protocol):
    """The two encoders as functions over normalised numpy arrays (torch or ONNX); not the vehicle's
    :class:`vehicle_sdk.encoders.Encoders`, which also normalises and measures distances."""

    def imu(self, imu: np.ndarray) -> np.ndarray:
        """[B, 3 T, 6] -> [B, T, H]."""
        ...

    def visual(self, flow: np.ndarray, shoulders: np.ndarray, box_size: np.ndarray) -> np.ndarray:
        """[B, T, 2], [B, T, 4], [B, T, 2] -> [B, T, H]."""
        ...


@dataclass
class TorchEncoders:
    """The training modules in eval mode, run without gradients."""

    imu_encoder: ImuEncoder
    visual_encoder: VisualEncoder

    def imu(self, imu: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return self.imu_encoder.eval()(torch.from_numpy(imu)).numpy()

    def visual(self, flow: np.ndarray, shoulders: np.ndarray, box_size: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            out = self.visual_encoder.eval()(torch.from_numpy(flow), torch.from_numpy(shoulders), torch.from_numpy(box_size))
            return out.numpy()

    def visual_flow(self, flow: np.ndarray) -> np.ndarray:
        """The flow branch alone, [B, T, 2] -> [B, T, H]."""
        with torch.no_grad():
            return self.visual_encoder.eval().flow_part(torch.from_numpy(flow)).numpy()

    def visual_body(self, shoulders: np.ndarray, box_size: np.ndarray) -> np.ndarray:
        """The shoulder and box branches, weighted and summed: [B, T, 4], [B, T, 2] -> [B, T, H]."""
        with torch.no_grad():
            return self.visual_encoder.eval().body_part(torch.from_numpy(shoulders), torch.from_numpy(box_size)).numpy()


@dataclass(frozen=True)
class WindowEmbeddings:
    """``imu`` [Q, T, H] per sample; ``track`` [P, T, H] per track, averaged over its superpixels."""

    imu: np.ndarray
    track: np.ndarray


def embed_imu(encoders: EncoderBackend, windows: WindowSet, normalisation: Normalisation, shift_samples: int = 0,
              chunk: int = 256) -> np.ndarray:
    """Every sample's IMU window, taken ``shift_samples`` later than the frames (within the stored margin): [Q, T, H]."""
    if abs(shift_samples) > windows.margin_samples:
        raise ValueError(f"shift {shift_samples} exceeds the stored margin of {windows.margin_samples} samples")
    first = windows.margin_samples + shift_samples
    parts = [encoders.imu(normalisation.imu_input(windows.imu[start : start + chunk, first : first + 3 * windows.frames]))
             for start in range(0, windows.sample_count, chunk)]
    return np.concatenate(parts) if parts else np.zeros((0, windows.frames, 0), np.float32)


def _superpixel_inputs(windows: WindowSet, normalisation: Normalisation,
                       chunk: int) -> Iterator[tuple[slice, tuple[np.ndarray, np.ndarray, np.ndarray]]]:
    """(rows, their normalised flow, shoulders and box inputs) for consecutive chunks of superpixel rows."""
    for start in range(0, windows.flow_px.shape[0], chunk):
        rows = slice(start, start + chunk)
        owner = windows.superpixel_track[rows]
        yield rows, normalisation.visual_input(windows.flow_px[rows], windows.shoulders_px[owner], windows.box_size_px[owner])


def embed_superpixels(encoders: EncoderBackend, windows: WindowSet, normalisation: Normalisation, chunk: int = 256) -> np.ndarray:
    """Every superpixel row with its track's shoulders and box size: [S, T, H] (row order of ``windows.flow_px``).

    Holds S × T × H floats: for validation and test sets. :func:`embed_windows` never holds them all.
    """
    parts = [encoders.visual(*inputs) for _, inputs in _superpixel_inputs(windows, normalisation, chunk)]
    return np.concatenate(parts) if parts else np.zeros((0, windows.frames, 0), np.float32)


def embed_windows(
    encoders: EncoderBackend, windows: WindowSet, normalisation: Normalisation, chunk: int = 256
) -> WindowEmbeddings:
    """Embed every sample's IMU (no clock shift) and every track (mean over its superpixels).

    Superpixel embeddings are summed into their track chunk by chunk, so memory grows with tracks, not with
    superpixels (a training set has about eight of those per track). With :class:`TorchEncoders` the
    shoulder and box branches, which are the same for every superpixel of a track, run once per track
    and are added to the mean of the flow branch: the same embedding in about 40 % of the visual LSTM work on
    validation sets (about 12 superpixels a track). A track without superpixels gets zeros either way.
    """
    imu = embed_imu(encoders, windows, normalisation, chunk=chunk)
    tracks = windows.shoulders_px.shape[0]
    counts = windows.track_superpixels[:, 1]
    if isinstance(encoders, TorchEncoders):
        flow = _sum_by_track(((rows, encoders.visual_flow(inputs[0]))
                              for rows, inputs in _superpixel_inputs(windows, normalisation, chunk)), windows, imu)
        body = np.zeros_like(flow)
        for start in range(0, tracks, chunk):
            span = slice(start, start + chunk)
            _, shoulders, box_size = normalisation.visual_input(
                np.zeros(windows.box_size_px[span].shape, np.float32), windows.shoulders_px[span], windows.box_size_px[span])
            body[span] = encoders.visual_body(shoulders, box_size)
        track = flow / np.maximum(counts, 1)[:, None, None] + body * (counts > 0)[:, None, None]
    else:
        sums = _sum_by_track(((rows, encoders.visual(*inputs))
                              for rows, inputs in _superpixel_inputs(windows, normalisation, chunk)), windows, imu)
        track = sums / np.maximum(counts, 1)[:, None, None]
    return WindowEmbeddings(imu=imu, track=track.astype(np.float32))


def _sum_by_track(parts: Iterator[tuple[slice, np.ndarray]], windows: WindowSet, imu: np.ndarray) -> np.ndarray:
    """Per track [P, T, H] (float64), the sum of its superpixel rows' embeddings from ``(rows, [rows, T, H])`` chunks.

    ``imu`` [Q, T, H] gives the width when there are no superpixel rows at all.
    """
    sums: np.ndarray | None = None
    for rows, part in parts:
        if sums is None:
            sums = np.zeros((windows.shoulders_px.shape[0], windows.frames, part.shape[-1]), np.float64)
        present, grouped = sums_by_owner(part, windows.superpixel_track[rows])
        sums[present] += grouped
    if sums is None:
        sums = np.zeros((windows.shoulders_px.shape[0], windows.frames, imu.shape[-1]), np.float64)
    return sums


def candidate_distances(windows: WindowSet, embeddings: WindowEmbeddings,
                        rule: str = ALL_STEPS_DISTANCE) -> list[np.ndarray]:
    """Per sample, the distance from its IMU embedding to each candidate's embedding under ``rule`` (one of
    :data:`vehicle_sdk.encoders.DISTANCE_RULES`), [N] each."""
    rule = rule_id(rule)
    if rule not in DISTANCE_RULES_BY_NAME.values():
        raise ValueError(f"unknown distance rule {rule!r}")
    distances = []
    for q in range(windows.sample_count):
        tracks = windows.candidate_tracks(q)
        in_view = in_view_steps(windows.box_size_px[tracks]) if rule == IN_VIEW_DISTANCE else None
        distances.append(embedding_distance(embeddings.imu[q], embeddings.track[tracks], in_view))
    return distances
