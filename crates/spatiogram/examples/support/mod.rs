//! What the studies share: their `[ENTRIES] [QUERIES]` arguments and the
//! benchmark population built with the service's recipe.
// each study uses only part of it
#![allow(dead_code)]

use spatiogram::{BuildParams, Prepared, Screen, ScreenParams, ScreenSet, Spatiogram};
use synth::cloud::CloudObject;
use synth::population::{population_with, query_view_with};

pub struct Study {
    pub queries: usize,
    pub objects: Vec<CloudObject>,
    pub entries: Vec<Spatiogram>,
    build: BuildParams,
}

impl Study {
    /// The population of `[ENTRIES]` (default 2,000) landmarks, 4 copies each,
    /// built with the service's recipe (rgYn8), or with `--paper` the paper's
    /// (rgY32, as the registry benchmark stores them).
    pub fn from_args(default_entries: usize, default_queries: usize) -> Self {
        let args: Vec<usize> = std::env::args()
            .skip(1)
            .filter_map(|a| a.parse().ok())
            .collect();
        let wanted = args.first().copied().unwrap_or(default_entries);
        let build = if std::env::args().any(|a| a == "--paper") {
            spatiogram::BuildParams::default()
        } else {
            vision::Recipe::Recognition.pipeline().build
        };
        let (objects, entries) = population_with(wanted / 4, 4, &build);
        Self {
            queries: args.get(1).copied().unwrap_or(default_queries),
            objects,
            entries,
            build,
        }
    }

    /// Query number `q`: a new view of a spread-out object, and that object.
    pub fn nth_query(&self, q: usize) -> (usize, Spatiogram) {
        let object = (q * 977 + 13) % self.objects.len();
        let azimuth = (q as f64 * 47.0 + 20.0) % 360.0;
        (object, self.query(object, azimuth, q as u64))
    }

    /// A new view of object `object`, built like the stored ones.
    pub fn query(&self, object: usize, azimuth_deg: f64, seed: u64) -> Spatiogram {
        query_view_with(&self.objects[object], azimuth_deg, seed, &self.build)
    }
}

/// The screens of `entries` (with their prepared forms `full`) in one set.
pub fn screen_set(entries: &[Spatiogram], full: &[Prepared], params: &ScreenParams) -> ScreenSet {
    let mut set = ScreenSet::default();
    for (s, p) in entries.iter().zip(full) {
        set.push(&Screen::new(s, p, params));
    }
    set
}
