//! Integration tests of the service: one binary (builds once). The core crates'
//! tests live with them in `crates/*/tests`.

mod api;
mod cli;
mod crash;
mod dashboard;
mod demo;
mod fusion;
mod fuzz;
mod hardening;
mod out_of_the_box;
mod query;
mod registry;
mod registry_frames;
mod replicas;
mod security;
mod support;
mod tidy;
