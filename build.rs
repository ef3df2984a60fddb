//! Generates the protobuf and gRPC code from `proto/` without a system `protoc`:
//! protox (a pure-Rust protobuf compiler) parses the files into a descriptor set,
//! which tonic-prost-build turns into Rust. The descriptor set is also written to
//! OUT_DIR for gRPC reflection.

use std::path::PathBuf;

const PROTOS: &[&str] = &[
    "proto/landmark/v1/spatiogram.proto",
    "proto/landmark/v1/registry.proto",
];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    for proto in PROTOS {
        println!("cargo:rerun-if-changed={proto}");
    }
    let descriptors = protox::compile(PROTOS, ["proto"])?;
    let out = PathBuf::from(std::env::var("OUT_DIR")?);
    std::fs::write(
        out.join("landmark_descriptor.bin"),
        prost::Message::encode_to_vec(&descriptors),
    )?;
    // The spatiogram messages double as the JSON shape of SPEC §8 (REST, export).
    let mut config = tonic_prost_build::configure();
    for message in ["Spatiogram", "Channel", "Bin", "Component"] {
        config = config.type_attribute(
            format!("landmark.v1.{message}"),
            "#[derive(serde::Serialize, serde::Deserialize, utoipa::ToSchema)] #[serde(default, deny_unknown_fields)]",
        );
    }
    // Answers whose REST JSON is the message field for field: REST serves them as
    // they are, so each has one encoder (api::convert).
    for message in [
        "CreateLandmarkResponse",
        "AddAspectResponse",
        "CompareResponse",
        "CurvePoint",
    ] {
        config = config.type_attribute(
            format!("landmark.v1.{message}"),
            "#[derive(serde::Serialize, utoipa::ToSchema)]",
        );
    }
    // ... and parts of REST answers that clients (and tests) read back.
    for message in ["AutoDecision", "AutoCandidate"] {
        config = config.type_attribute(
            format!("landmark.v1.{message}"),
            "#[derive(serde::Serialize, serde::Deserialize, utoipa::ToSchema)]",
        );
    }
    config
        .build_server(true)
        .build_client(true)
        .compile_fds(descriptors)?;
    Ok(())
}
