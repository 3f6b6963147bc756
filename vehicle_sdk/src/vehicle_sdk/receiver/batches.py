"""Opening one SealedBatch of a verified grant (pure): authenticate, decrypt, decode with the shared
codec (``shared_proto.batch``), and check that what came out is what the grant allows (docs/protocol.md, "The IMU stream")."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from google.protobuf.message import DecodeError
from shared_proto.batch import MAX_BATCH_SAMPLES, BatchDecodeError, decode_batch
from rendezvous.v1 import common_pb2, imu_pb2
from shared_proto.contract import NONCE_BYTES
from shared_proto.sealing import SealError, open_sealed_batch

from vehicle_sdk.imu_window import IMU_CHANNELS
from vehicle_sdk.receiver.consent import VerifiedGrant
from vehicle_sdk.receiver.rejections import RejectReason, Rejected
from vehicle_sdk.receiver.sequence_window import SequenceWindow


@dataclass(frozen=True)
class OpenedBatch:
    """An authenticated, decoded batch.

    ``samples`` [n, 6] float64: (a in m/s², ω in rad/s), device frame; the columns of a field the batch
    does not carry are zero. ``is_gap`` [n] bool. Sample i lies at ``first_sample_utc_ns + i *
    sample_period_ns`` on the phone's UTC estimate.
    """

    sequence: int
    first_sample_utc_ns: int
    sample_period_ns: int
    fields: frozenset[int]
    samples: np.ndarray
    is_gap: np.ndarray
    clock_uncertainty_ns: int

    @property
    def first_grid_index(self) -> int:
        """Absolute grid index (``utc_ns // period``) of the first sample."""
        return self.first_sample_utc_ns // self.sample_period_ns


def parse_sealed_batch(payload: bytes) -> imu_pb2.SealedBatch:
    """The SealedBatch in ``payload``, or :class:`Rejected` (garbage)."""
    try:
        return imu_pb2.SealedBatch.FromString(payload)
    except (DecodeError, ValueError) as error:
        raise Rejected(RejectReason.GARBAGE, f"not a SealedBatch: {error}") from error


def _decoded_arrays(batch: imu_pb2.ImuBatch) -> tuple[np.ndarray, np.ndarray]:
    """(samples [n, 6], is_gap [n]) of an ImuBatch, through the one codec of both sides."""
    decoded = decode_batch(batch)
    samples = np.zeros((batch.sample_count, IMU_CHANNELS), dtype=np.float64)
    if decoded.acceleration_mps2 is not None:
        samples[:, :3] = decoded.acceleration_mps2
    if decoded.rotation_rate_radps is not None:
        samples[:, 3:] = decoded.rotation_rate_radps
    return samples, np.asarray(decoded.gap, dtype=bool)


def open_batch(
    sealed: imu_pb2.SealedBatch,
    grant: VerifiedGrant,
    sequence_window: SequenceWindow,
    *,
    period_ns: int,
    clock_tolerance_ns: int,
) -> OpenedBatch:
    """Check and open ``sealed`` for ``grant``, or raise :class:`Rejected` naming the failed check.

    The sequence window is only consulted here; the caller records the sequence once the batch is kept.
    """
    if sealed.grant_id != grant.grant_id:
        raise Rejected(RejectReason.BAD_KEY, "batch names another grant than its key")
    sequence_window.check(sealed.sequence)
    if len(sealed.nonce) != NONCE_BYTES:
        raise Rejected(RejectReason.GARBAGE, f"nonce is {len(sealed.nonce)} bytes")
    try:
        # The one implementation of the envelope (shared_proto.sealing): authenticate (ride, grant and sequence
        # bound in), decrypt, parse, and check the inner sequence against the outer one.
        batch = open_sealed_batch(sealed, grant.batch_key, grant.ride_id)
    except SealError as error:
        raise Rejected(RejectReason.TAMPERED, str(error)) from error
    if batch.sample_period_ns != period_ns:
        raise Rejected(RejectReason.MALFORMED_BATCH, f"sample period {batch.sample_period_ns} ns, expected {period_ns}")
    if not 0 < batch.sample_count <= MAX_BATCH_SAMPLES:
        raise Rejected(RejectReason.MALFORMED_BATCH, f"sample count {batch.sample_count}")
    expected_sequence = batch.first_sample_utc_ns // period_ns - grant.not_before_utc_ns // period_ns
    if batch.sequence != expected_sequence:
        raise Rejected(
            RejectReason.SEQUENCE_MISMATCH,
            f"sequence {batch.sequence} does not match its first sample's grid index ({expected_sequence})",
        )
    fields = frozenset(batch.fields)
    if len(fields) != len(batch.fields) or not fields:
        raise Rejected(RejectReason.MALFORMED_BATCH, f"fields {list(batch.fields)}")
    if not fields <= grant.fields:
        raise Rejected(RejectReason.OUT_OF_GRANT, f"batch carries fields {sorted(fields - grant.fields)} not granted")
    last_sample_utc_ns = batch.first_sample_utc_ns + (batch.sample_count - 1) * period_ns
    if last_sample_utc_ns > grant.not_after_utc_ns + clock_tolerance_ns:
        raise Rejected(RejectReason.OUT_OF_GRANT, "batch holds samples after the grant's end")
    has_acceleration = len(batch.acceleration_delta_counts) > 0
    has_rotation = len(batch.rotation_rate_delta_counts) > 0
    if has_acceleration != (common_pb2.IMU_FIELD_ACCELERATION in fields) or has_rotation != (
        common_pb2.IMU_FIELD_ROTATION_RATE in fields
    ):
        raise Rejected(RejectReason.OUT_OF_GRANT, "batch carries data of a field it does not list")
    try:
        samples, is_gap = _decoded_arrays(batch)
    except BatchDecodeError as error:
        raise Rejected(RejectReason.MALFORMED_BATCH, f"batch does not decode: {error}") from error
    if samples.shape != (batch.sample_count, IMU_CHANNELS) or is_gap.shape != (batch.sample_count,):
        raise Rejected(RejectReason.MALFORMED_BATCH, "decoded arrays do not match the sample count")
    if not np.all(np.isfinite(samples)):
        raise Rejected(RejectReason.MALFORMED_BATCH, "decoded values are not finite")
    return OpenedBatch(
        sequence=batch.sequence,
        first_sample_utc_ns=batch.first_sample_utc_ns,
        sample_period_ns=period_ns,
        fields=fields,
        samples=samples,
        is_gap=is_gap,
        clock_uncertainty_ns=batch.clock_uncertainty_ns,
    )
