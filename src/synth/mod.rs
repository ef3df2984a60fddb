//! Synthetic landmarks for tests, benchmarks and the demo (pure, seeded).
//!
//! - [`cloud`]: coloured primitive objects sampled directly as view-frame point
//!   clouds (no camera model), for exercising the spatiogram core.

pub mod cloud;
