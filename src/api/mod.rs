//! The transports: gRPC (tonic) and REST (axum), thin adapters over the registry,
//! and the one error mapping both use.

pub mod admin;
pub mod conn;
pub mod convert;
pub mod error;
pub mod feed;
pub mod grpc;
pub mod http;
pub mod metrics;
pub mod server;
pub mod tls;
