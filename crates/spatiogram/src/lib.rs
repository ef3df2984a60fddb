//! The spatiogram core: model, similarity, orientation, building, fusion, top-k.
//!
//! Pure: no I/O, no async, no serialisation. Slices and nalgebra types in, values
//! or a [`SpatiogramError`] naming the offending field out. A robot could embed it.
//!
//! - [`model`]: validated types ([`Gaussian`], [`Mixture`], [`Bin`], [`Channel`], [`Spatiogram`]).
//! - [`scheme`]: binning schemes (`rgY32` default), rgY of a pixel.
//! - [`similarity`]: ψ, ψᵐᵐ, ρ_c, ρ, ρ̂ and rotation-free upper bounds, on [`Prepared`].
//! - [`orientation`]: yaw search (coarse grid, then both best peaks zoomed together).
//! - [`builder`]: single-Gaussian and k-means mixture spatiograms from points.
//! - [`fusion`]: the `aspects` and `cluster` strategies with bounded growth.
//! - [`search`]: pruned, parallel top-k with yaw, exact w.r.t. exhaustive search.
//! - [`registration`]: aspects registered to each other when their origins are
//!   single-view estimates.
//! - [`origin`]: the query-origin search (origin offset and yaw together) and its top-k.
//! - [`screen`]: a yaw- and offset-free upper bound on similarity, a dot product.
//! - [`screened`]: the top-k the registry runs: screen, grid stage on stand-ins,
//!   full search on the best, certified (or exact on request).
//! - [`names`]: the names of enumerated parameters in config files and requests.

pub mod builder;
pub mod error;
pub mod fusion;
pub(crate) mod kernel;
pub mod model;
pub mod names;
pub mod orientation;
pub mod origin;
pub mod registration;
pub mod rng;
pub mod scheme;
pub mod screen;
pub mod screened;
pub mod search;
pub mod similarity;
pub(crate) mod sym3;

pub use builder::{build_spatiogram, BinModel, BuildParams, KMeansParams};
pub use error::SpatiogramError;
pub use fusion::{
    fold, fold_all, fuse, fuse_registered, reduced, Aspect, FusionParams, FusionStrategy, Placed,
};
pub use kernel::{kernel_path, KernelPath};
pub use model::{Bin, Channel, Component, CovarianceFloor, Gaussian, Mixture, Spatiogram};
pub use orientation::{estimate_yaw, Peak, YawCue, YawEstimate, YawSearch, YawSearchParams};
pub use origin::{yaw_on_channels, GridBest, OriginMatch, OriginSearch, OriginSearchParams};
pub use registration::{register, register_one, register_set, RegistrationParams};
pub use scheme::{rgy_of_rgb, ChannelSpec, Luma, Scheme, RELATIVE_LUMA_MAX};
pub use screen::{screen_of, Screen, ScreenBin, ScreenParams, ScreenQuery, ScreenSet};
pub use screened::{
    screened_top_k, stand_in, Candidate, Entries, QueryPlan, Scoring, Screened, ScreenedMatch,
    ScreenedParams, ScreenedStats,
};
pub use search::{top_k, top_k_exhaustive, Match, SearchStats, TopKParams};
pub use similarity::{
    rho_channels, similarity, upper_bound, Combine, Measure, Precision, Prepared, SimilarityParams,
};
