//! # landmark-registry
//!
//! A base-station service that lets a team of robots share the landmarks they see,
//! described as mixture-of-Gaussians terrain spatiograms (colour histograms whose
//! bins carry 3-D Gaussians of where each colour sits in the landmark's frame).
//!
//! ## Layout
//! The pure core is in its own crates (`crates/`), re-exported here so the service
//! reads `crate::spatiogram::…`; the compiler keeps them free of I/O and transport:
//! - [`spatiogram`]: model, similarity, orientation, building, fusion, top-k.
//! - [`vision`]: frames to spatiograms (decoding, camera model, stereo, pipeline).
//!
//! The service on top, arrows pointing down:
//! - [`api`]: the transports (REST in `api::http`, gRPC in `api::grpc`), the one
//!   error mapping, listeners, TLS, metrics.
//! - [`registry`]: the application layer both transports call (validation, ingest,
//!   fusion, query, admin) and the in-memory index.
//! - [`store`]: SQLite through sqlx (`migrations/`); [`domain`]: plain types shared
//!   by registry and store.
//! - [`svg`]: spatiogram projections and similarity matrices as SVG (dashboards, CLI).
//! - [`wire`]: the protobuf types (`landmark.v1`) and domain conversions.
//! - [`auth`]: API keys and roles; [`config`]: the one configuration (file, env, flags).
//! - [`cli`]: the command-line client (gRPC) and the demo (which alone renders
//!   its robots' frames with the `synth` crate; tests and benchmarks use it as a
//!   dev-dependency).
//!
//! See ARCHITECTURE.md for the bird's-eye view and the invariants.

pub mod api;
pub mod auth;
pub mod cli;
pub mod config;
pub mod domain;
pub mod registry;
pub mod store;
pub mod svg;
pub mod wire;

pub use spatiogram;
pub use vision;
