//! The wire contract's messages (`rendezvous.v1`), generated at build time from
//! `shared_proto/proto/rendezvous/v1/*.proto`. DO NOT EDIT: change the `.proto` files.
#![allow(missing_docs, clippy::all)]
include!(concat!(env!("OUT_DIR"), "/rendezvous.v1.rs"));

/// The serialised `google.protobuf.FileDescriptorSet` of the contract's `.proto` files, for reflection
/// (reading proto3 JSON, printing messages by field name) without a second copy of the schema.
pub const FILE_DESCRIPTOR_SET: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/rendezvous_v1.fds"));
