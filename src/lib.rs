//! # landmark-registry
//!
//! A base-station service that lets a team of robots share the landmarks they see,
//! described as mixture-of-Gaussians terrain spatiograms (colour histograms whose
//! bins carry 3-D Gaussians of where each colour sits in the landmark's frame).
//!
//! ## Layout
//! - [`spatiogram`]: the pure core (model, similarity, orientation, fusion, top-k).
//! - [`vision`]: frames to spatiograms (decoding, camera model, stereo, pipeline).
//! - [`svg`]: spatiogram projections and similarity matrices as SVG (dashboards, CLI).
//! - [`wire`]: the protobuf types (`landmark.v1`) and domain conversions.
//! - [`auth`]: API keys and roles; [`config`]: the one configuration (file, env, flags).
//! - [`cli`]: the command-line client (gRPC) and the demo.
//! - [`synth`]: synthetic landmarks and stereo scenes for tests, benchmarks and the demo.
//!
//! See ARCHITECTURE.md for the bird's-eye view and the invariants.

pub mod api;
pub mod auth;
pub mod cli;
pub mod config;
pub mod domain;
pub mod registry;
pub mod spatiogram;
pub mod store;
pub mod svg;
pub mod synth;
pub mod vision;
pub mod wire;
