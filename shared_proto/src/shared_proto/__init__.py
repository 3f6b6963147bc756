"""Rendezvous wire contract shared by the phone and vehicle SDKs.

The protobuf messages themselves are generated into the ``rendezvous.v1`` package (see
``shared_proto.codegen``); this package holds the hand-written parts of the contract: Zenoh key
expressions (:mod:`shared_proto.keys`), the byte layouts that cryptography binds
(:mod:`shared_proto.contract`), the vehicle identity's text form (:mod:`shared_proto.identity`)
and the golden vectors (:mod:`shared_proto.vectors`).
"""

from shared_proto.contract import PROTOCOL_VERSION

__all__ = ["PROTOCOL_VERSION"]
