//! Integration tests: one binary for the whole crate (builds once).

mod api;
mod crash;
mod recognition_benchmark;
mod registry;
mod registry_frames;
mod security;
mod spatiogram_claims;
mod spatiogram_golden;
mod spatiogram_props;
mod spatiogram_search;
mod support;
mod vision_pipeline;
mod vision_stereo;
