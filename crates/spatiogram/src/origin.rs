//! Search of the query's horizontal origin together with its yaw.
//!
//! A single view cannot see how deep a landmark is, so the origin a query's
//! pipeline estimates is off the landmark's axis by up to its depth radius, and
//! rotating it about the wrong point spoils the yaw (BENCHMARKS.md,
//! "Recognition"). This searches a grid of horizontal offsets of the query's
//! origin (view-frame x across, z along the view) with the coarse yaw grid,
//! refines the best offset and yaw jointly, and finishes with the SPEC §6 yaw
//! search at that offset. Only the Cauchy–Schwarz bound prunes: it holds for any
//! rigid motion, while the pairwise bound assumes rotation about the axis.

use std::collections::HashMap;
use std::sync::Mutex;

use super::error::{Result, SpatiogramError};
use super::orientation::{Peak, YawEstimate, YawSearch, YawSearchParams};
use super::search::{
    best_in_bound_order, by_cs_bound, similarity_floor, top_k, Match, TopKParams, PARALLEL_MIN,
};
use super::similarity::{Prepared, SimilarityParams};
use super::Spatiogram;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OriginSearchParams {
    /// Offsets across the view in [−across_m, across_m].
    pub across_m: f64,
    /// Offsets along the view in [−along_m, along_m].
    pub along_m: f64,
    pub step_m: f64,
    /// After the grid, the best offset is refined this many times on its 8
    /// neighbours at half the previous spacing (with the yaw, jointly).
    pub refine_levels: u32,
}

impl Default for OriginSearchParams {
    /// ±0.2 m across, ±0.4 m along in 0.2 m steps (15 offsets), refined twice (to
    /// 5 cm): the measured best in the recognition benchmark.
    fn default() -> Self {
        Self {
            across_m: 0.2,
            along_m: 0.4,
            step_m: 0.2,
            refine_levels: 2,
        }
    }
}

impl OriginSearchParams {
    /// The defaults, by name.
    pub fn standard() -> Self {
        Self::default()
    }

    pub fn validate(&self) -> Result<()> {
        let bad = |field: &str, reason: &str| {
            Err(SpatiogramError::invalid(
                format!("origin_search.{field}"),
                reason,
            ))
        };
        if !(self.step_m.is_finite() && self.step_m > 0.0) {
            return bad("step_m", "must be a number > 0");
        }
        for (field, v) in [("across_m", self.across_m), ("along_m", self.along_m)] {
            if !(v.is_finite() && (0.0..=2.0).contains(&v)) {
                return bad(field, "must be a number in [0, 2]");
            }
            if v / self.step_m > 20.0 {
                return bad(field, "more than 20 steps each way");
            }
        }
        if self.refine_levels > 8 {
            return bad("refine_levels", "must be at most 8");
        }
        Ok(())
    }

    /// The grid offsets (view-frame x, z), the zero offset first.
    pub fn offsets(&self) -> Vec<[f64; 2]> {
        let nx = (self.across_m / self.step_m + 1e-9).floor() as i32;
        let nz = (self.along_m / self.step_m + 1e-9).floor() as i32;
        let mut out = vec![[0.0, 0.0]];
        for i in -nx..=nx {
            for j in -nz..=nz {
                if (i, j) != (0, 0) {
                    out.push([f64::from(i) * self.step_m, f64::from(j) * self.step_m]);
                }
            }
        }
        out
    }
}

/// A query ready for origin-and-yaw search against many candidates.
pub struct OriginSearch {
    query: Spatiogram,
    prepared: Prepared,
    grid: Vec<([f64; 2], Prepared)>,
    yaws: Vec<f64>,
    params: OriginSearchParams,
    yaw: YawSearchParams,
    /// Translated queries by lattice point (units of the finest refinement
    /// spacing), shared by all candidates: neighbouring refinements revisit them.
    cache: Mutex<HashMap<(i64, i64), Prepared>>,
}

/// A match found by [`OriginSearch`]: its yaw estimate and the origin offset
/// (view-frame x, z in metres) at which it was found.
#[derive(Debug, Clone, PartialEq)]
pub struct OriginMatch {
    pub estimate: YawEstimate,
    pub offset_m: [f64; 2],
}

impl OriginSearch {
    pub fn new(
        query: &Spatiogram,
        params: OriginSearchParams,
        yaw: YawSearchParams,
    ) -> Result<Self> {
        params.validate()?;
        yaw.validate()?;
        let grid = params
            .offsets()
            .into_iter()
            .map(|o| Ok((o, Prepared::new(&query.translated([o[0], 0.0, o[1]])?))))
            .collect::<Result<Vec<_>>>()?;
        let n = yaw.grid_len();
        let yaws = (0..n)
            .map(|i| i as f64 * std::f64::consts::TAU / n as f64)
            .collect();
        Ok(Self {
            query: query.clone(),
            prepared: Prepared::new(query),
            grid,
            yaws,
            params,
            yaw,
            cache: Mutex::default(),
        })
    }

    /// The untranslated query (its bounds hold for every offset).
    pub fn prepared(&self) -> &Prepared {
        &self.prepared
    }

    /// The query translated by `offset`, snapped to the refinement lattice so
    /// that the same point always gives the same (cached) spatiogram.
    fn moved(&self, offset: [f64; 2]) -> Result<Prepared> {
        let unit = self.params.step_m / f64::from(1u32 << self.params.refine_levels);
        let key = (
            (offset[0] / unit).round() as i64,
            (offset[1] / unit).round() as i64,
        );
        if let Some(p) = self
            .cache
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .get(&key)
        {
            return Ok(p.clone());
        }
        let exact = [key.0 as f64 * unit, key.1 as f64 * unit];
        let p = Prepared::new(&self.query.translated([exact[0], 0.0, exact[1]])?);
        self.cache
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .insert(key, p.clone());
        Ok(p)
    }

    /// The best (offset, yaw) against one candidate.
    pub fn search(
        &self,
        candidate: &Prepared,
        similarity: SimilarityParams,
    ) -> Result<OriginMatch> {
        let mut best = (f64::NEG_INFINITY, [0.0, 0.0], 0.0);
        for (offset, moved) in &self.grid {
            let values = moved.similarities_at(candidate, &self.yaws, similarity);
            for (&yaw, &s) in self.yaws.iter().zip(&values) {
                if s > best.0 {
                    best = (s, *offset, yaw);
                }
            }
        }
        let mut spacing = self.params.step_m;
        let mut yaw_step = self.yaw.coarse_step_deg.to_radians();
        for _ in 0..self.params.refine_levels {
            spacing *= 0.5;
            yaw_step *= 0.5;
            let (centre, yaw) = (best.1, best.2);
            let yaws: Vec<f64> = (-2..=2).map(|k| yaw + f64::from(k) * yaw_step).collect();
            for i in -1..=1 {
                for j in -1..=1 {
                    let offset = [
                        centre[0] + f64::from(i) * spacing,
                        centre[1] + f64::from(j) * spacing,
                    ];
                    let values = self
                        .moved(offset)?
                        .similarities_at(candidate, &yaws, similarity);
                    for (&y, &s) in yaws.iter().zip(&values) {
                        if s > best.0 {
                            best = (s, offset, y);
                        }
                    }
                }
            }
        }
        let moved = self.moved(best.1)?;
        let mut estimate = YawSearch::new(&moved, self.yaw)?.search(candidate, similarity, false);
        if best.0 > estimate.best.similarity {
            estimate.best = Peak {
                yaw: best.2.rem_euclid(std::f64::consts::TAU),
                similarity: best.0,
            };
        }
        Ok(OriginMatch {
            estimate,
            offset_m: best.1,
        })
    }
}

/// The k best candidates by origin-and-yaw search, best first (ties by id), and
/// only those at or above `min_similarity` (see [`super::TopKParams::min_similarity`]).
/// Candidates are visited in order of their Cauchy–Schwarz bound and skipped
/// once that bound is below the k-th score, so the result equals scoring all.
pub fn top_k_with_origin<Id>(
    search: &OriginSearch,
    candidates: &[(Id, &Prepared)],
    k: usize,
    similarity: SimilarityParams,
    min_similarity: Option<f64>,
) -> Result<Vec<(Match<Id>, [f64; 2])>>
where
    Id: Ord + Copy + Send + Sync,
{
    let floor = similarity_floor(min_similarity)?;
    let query = search.prepared();
    let comparable: Vec<&(Id, &Prepared)> = candidates
        .iter()
        .filter(|(_, c)| c.scheme() == query.scheme())
        .collect();
    if k == 0 {
        return Ok(Vec::new());
    }
    let parallel = comparable.len() >= PARALLEL_MIN;
    let order = by_cs_bound(query, &comparable, similarity, parallel);
    let visited = best_in_bound_order(
        &order,
        k,
        floor,
        parallel,
        |_, _| false,
        |id, c| {
            let m = search.search(c, similarity)?;
            let found = Match {
                id,
                similarity: m.estimate.best.similarity,
                yaw: Some(m.estimate),
            };
            Ok((found, m.offset_m))
        },
    )?;
    Ok(visited.best)
}

/// The k best candidates for `query`, best first (ties by id), exactly as scoring
/// every candidate would rank them: with the yaw search, and the origin search as
/// well when `origin` is given (each match carries the offset it scored best at,
/// `[0, 0]` without one); compared as given when `params.yaw` is `None`. The one
/// ranking the registry and the benchmarks run.
pub fn rank<Id>(
    query: &Spatiogram,
    candidates: &[(Id, &Prepared)],
    params: &TopKParams,
    origin: Option<OriginSearchParams>,
) -> Result<Vec<(Match<Id>, [f64; 2])>>
where
    Id: Ord + Copy + Send + Sync,
{
    match (origin, params.yaw) {
        (Some(origin), Some(yaw)) => {
            let search = OriginSearch::new(query, origin, yaw)?;
            top_k_with_origin(
                &search,
                candidates,
                params.k,
                params.similarity,
                params.min_similarity,
            )
        }
        _ => Ok(top_k(&Prepared::new(query), candidates, params)?
            .0
            .into_iter()
            .map(|m| (m, [0.0, 0.0]))
            .collect()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Bin, Channel, Component, Gaussian, Mixture, Scheme};

    fn blob_spatiogram(centres: &[[f64; 3]]) -> Spatiogram {
        let bins: Vec<Bin> = centres
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let g = Gaussian::new(*c, [0.01, 0.0, 0.0, 0.02, 0.0, 0.015]).unwrap();
                let mixture = Mixture::new(vec![Component {
                    weight: 1.0,
                    gaussian: g,
                }])
                .unwrap();
                Bin::new(i as u16 * 3, 1.0 / centres.len() as f64, mixture).unwrap()
            })
            .collect();
        let channel = Channel::new(bins).unwrap();
        Spatiogram::new(
            Scheme::rgy(32).unwrap(),
            1000,
            vec![channel.clone(), channel.clone(), channel],
        )
        .unwrap()
    }

    #[test]
    fn finds_the_yaw_of_a_query_whose_origin_is_off_the_axis() {
        // An asymmetric landmark about its axis; the query sees it rotated by 40°
        // about the axis, with its origin 0.3 m off along the view.
        let entry = blob_spatiogram(&[[0.4, 0.2, 0.0], [-0.2, 0.5, 0.3], [0.0, 0.9, -0.35]]);
        let yaw = 40f64.to_radians();
        let rotated = entry
            .rotated_yaw(-yaw)
            .translated([0.0, 0.0, -0.3])
            .unwrap();
        let candidate = Prepared::new(&entry);
        let plain = YawSearch::new(&Prepared::new(&rotated), YawSearchParams::default())
            .unwrap()
            .search(&candidate, SimilarityParams::default(), false);
        let search = OriginSearch::new(
            &rotated,
            OriginSearchParams::default(),
            YawSearchParams::default(),
        )
        .unwrap();
        let found = search
            .search(&candidate, SimilarityParams::default())
            .unwrap();
        let err = |y: f64| crate::orientation::circular_distance(y, yaw).to_degrees();
        assert!(
            err(found.estimate.best.yaw) < 2.0,
            "yaw {}°",
            found.estimate.best.yaw_deg()
        );
        assert!(found.estimate.best.similarity > plain.best.similarity);
        assert!(
            (found.offset_m[1] - 0.3).abs() < 0.06,
            "offset {:?}",
            found.offset_m
        );

        let other = Prepared::new(&blob_spatiogram(&[[0.1, 0.1, 0.1], [0.3, 0.3, -0.2]]));
        let cands = [(0u32, &candidate), (1u32, &other)];
        let top = top_k_with_origin(&search, &cands, 1, SimilarityParams::default(), None).unwrap();
        assert_eq!(top.len(), 1);
        assert_eq!(top[0].0.id, 0);
    }
}
