//! Generates the `rendezvous.v1` prost types from the SAME `.proto` files the Python SDKs use
//! (`../shared_proto/proto`), with protox (a pure-Rust protobuf compiler: no `protoc` needed).

use std::path::PathBuf;

use prost::Message;

fn main() {
    // Read at run time, not compiled in: a build script cached in a target dir shared with another checkout
    // would otherwise read that checkout's .proto files (or fail where it is gone).
    let manifest_dir = std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR");
    let root = PathBuf::from(manifest_dir).join("../shared_proto/proto");
    let files: Vec<PathBuf> = ["booking", "clock", "common", "consent", "imu", "match"]
        .iter()
        .map(|name| root.join(format!("rendezvous/v1/{name}.proto")))
        .collect();
    for file in &files {
        println!("cargo:rerun-if-changed={}", file.display());
    }
    let descriptors = protox::compile(&files, [&root]).expect("the contract's .proto files compile");
    // The descriptors themselves, for reflection (the golden vectors' proto3 JSON is read through them).
    let out_dir = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets OUT_DIR"));
    std::fs::write(out_dir.join("rendezvous_v1.fds"), descriptors.encode_to_vec()).expect("OUT_DIR is writable");
    prost_build::Config::new().compile_fds(descriptors).expect("prost generates the contract's types");
}
