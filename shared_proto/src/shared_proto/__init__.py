"""Rendezvous wire contract shared by the phone and vehicle SDKs.

The protobuf messages themselves are generated into the ``rendezvous.v1`` package (see
``shared_proto.codegen``); this package holds the hand-written parts of the contract, the one
implementation that both SDKs import: Zenoh key expressions (:mod:`shared_proto.keys`) and grant ids
(:mod:`shared_proto.grant_id`), the Zenoh session config (:mod:`shared_proto.zenoh_config`), the byte
layouts that cryptography binds (:mod:`shared_proto.contract`), sealing and opening
(:mod:`shared_proto.sealing`), the ImuBatch codec (:mod:`shared_proto.batch`), the IMU pipeline that
makes what a batch carries (:mod:`shared_proto.imu`), ride tickets (:mod:`shared_proto.booking`), key
files (:mod:`shared_proto.key_files`), the vehicle identity's text form (:mod:`shared_proto.identity`)
and the golden vectors (:mod:`shared_proto.vectors`). It imports neither SDK.
"""

from shared_proto.contract import PROTOCOL_VERSION

__all__ = ["PROTOCOL_VERSION"]
