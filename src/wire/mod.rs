//! The generated protobuf types (`landmark.v1`) and their conversions to and from
//! the domain. Both the store (descriptor blobs) and the gRPC adapter use it, so it
//! sits below both.

#[allow(clippy::all, clippy::pedantic)]
pub mod pb {
    tonic::include_proto!("landmark.v1");
}

/// The encoded descriptor set, for gRPC reflection.
pub const FILE_DESCRIPTOR_SET: &[u8] = tonic::include_file_descriptor_set!("landmark_descriptor");

mod convert;
pub mod index_record;
pub mod json;
pub mod meta;
mod observation;
mod reader;
mod spatiogram;

pub use observation::frame_observation_id;
pub use spatiogram::{
    decode_spatiogram_blob, encode_spatiogram_blob, protobuf_blob, spatiogram_from_pb,
    spatiogram_to_pb, BLOB_FORMAT,
};
