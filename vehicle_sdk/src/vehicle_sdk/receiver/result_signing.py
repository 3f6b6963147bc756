"""Signing the vehicle's MatchResults so the rider's phone can trust them (docs/protocol.md, "Results")."""

from __future__ import annotations

from rendezvous.v1 import match_pb2
from shared_proto.contract import MATCH_CONTEXT, signing_input

from vehicle_sdk.vehicle_keys import VehicleKeys


def sign_match_result(result: match_pb2.MatchResult, vehicle: VehicleKeys) -> bytes:
    """The serialised SignedMatchResult of ``result``, signed with the vehicle's Ed25519 key."""
    if result.vehicle_id != vehicle.vehicle_id:
        raise ValueError(f"result names vehicle {result.vehicle_id!r}, this is {vehicle.vehicle_id!r}")
    result_bytes = result.SerializeToString(deterministic=True)
    signature = vehicle.signing_private_key.sign(signing_input(MATCH_CONTEXT, result_bytes))
    return match_pb2.SignedMatchResult(result=result_bytes, signature=signature).SerializeToString(
        deterministic=True
    )
