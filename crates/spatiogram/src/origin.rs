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
use std::sync::{Arc, Mutex};

use super::error::{Result, SpatiogramError};
use super::orientation::{Peak, YawEstimate, YawSearch, YawSearchParams};
use super::similarity::{Precision, Prepared, SimilarityParams};
use super::Spatiogram;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OriginSearchParams {
    /// Offsets across the view in [−across_m, across_m].
    pub across_m: f64,
    /// Offsets along the view in [−along_m, along_m].
    pub along_m: f64,
    pub step_m: f64,
    /// After the grid, the best offset is refined this many times on itself and
    /// its 4 axis neighbours at half the previous spacing (with the yaw, jointly;
    /// the 8 neighbours cost 9/5 as much and recognised the same, BENCHMARKS.md
    /// "Fleet scale").
    pub refine_levels: u32,
    /// Yaw spacing of the grid stage (degrees).
    pub grid_yaw_step_deg: f64,
    /// Components per bin of the query in the grid stage (mixtures merged down
    /// to it; 0 keeps them as they are).
    pub grid_components: usize,
}

impl Default for OriginSearchParams {
    /// ±0.2 m across, ±0.4 m along in 0.2 m steps (15 offsets), refined twice (to
    /// 5 cm): the measured best in the recognition benchmark. The grid at 15° with
    /// the query's mixtures merged to two Gaussians per bin: as good as the full
    /// grid at 10° (one per bin loses two of 128 at test size), and far cheaper
    /// (BENCHMARKS.md, "Fleet scale").
    fn default() -> Self {
        Self {
            across_m: 0.2,
            along_m: 0.4,
            step_m: 0.2,
            refine_levels: 2,
            grid_yaw_step_deg: 15.0,
            grid_components: 2,
        }
    }
}

impl OriginSearchParams {
    /// The defaults, by name.
    pub fn standard() -> Self {
        Self::default()
    }

    /// A single zero offset and no refinement: the yaw search alone, behind the
    /// grid stage's cheap estimate (for the screened search).
    pub fn yaw_only() -> Self {
        Self {
            across_m: 0.0,
            along_m: 0.0,
            refine_levels: 0,
            ..Self::default()
        }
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
        if !(self.grid_yaw_step_deg.is_finite() && (1.0..=90.0).contains(&self.grid_yaw_step_deg)) {
            return bad("grid_yaw_step_deg", "must be a number in [1, 90]");
        }
        if self.grid_components > crate::builder::MAX_MIXTURE_COMPONENTS {
            return bad("grid_components", "must be at most 64");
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

/// The grid stage and the sweep only pick where the full search starts and
/// which candidates it runs on: f32 terms are enough for that, and cost half.
const GRID: Precision = Precision::Coarse;

/// A query ready for origin-and-yaw search against many candidates.
///
/// The search runs in two stages: a grid of offsets × the coarse yaw grid (the
/// costly part, which may run on cheaper stand-ins: the query and the candidate
/// with their mixtures merged, [`crate::reduced`]), then a joint refinement of
/// offset and yaw and the SPEC §6 yaw search there on the full spatiograms. Every
/// similarity it reports is a full one at some offset and yaw.
pub struct OriginSearch {
    prepared: Prepared,
    /// The query of the grid stage (its mixtures merged) and the grid's offsets,
    /// the zero offset first.
    grid_query: Prepared,
    offsets: Vec<[f64; 2]>,
    yaws: Vec<f64>,
    /// The sweep's offsets (the zero offset and its axis neighbours in the grid)
    /// and yaws (every other grid yaw).
    sweep_offsets: Vec<[f64; 2]>,
    sweep_yaws: Vec<f64>,
    params: OriginSearchParams,
    yaw: YawSearchParams,
    /// Translated queries by lattice point (units of the finest refinement
    /// spacing), shared by all candidates: the yaw searches at the offsets the
    /// refinement settles on (many candidates settle on the same few). The
    /// refinement levels themselves evaluate their offsets as shifts of the
    /// untranslated query and need no translated copy.
    cache: Mutex<HashMap<(i64, i64), Arc<Prepared>>>,
}

/// A match found by [`OriginSearch`]: its yaw estimate and the origin offset
/// (view-frame x, z in metres) at which it was found.
#[derive(Debug, Clone, PartialEq)]
pub struct OriginMatch {
    pub estimate: YawEstimate,
    pub offset_m: [f64; 2],
}

/// The best grid point of the first stage against one candidate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridBest {
    /// The similarity there (of the stand-ins when the grid ran on them).
    pub similarity: f64,
    pub offset_m: [f64; 2],
    pub yaw: f64,
}

impl OriginSearch {
    pub fn new(
        query: &Spatiogram,
        params: OriginSearchParams,
        yaw: YawSearchParams,
    ) -> Result<Self> {
        params.validate()?;
        yaw.validate()?;
        let grid_query = match params.grid_components {
            0 => query.clone(),
            m => crate::fusion::reduced(query, m),
        };
        let grid_query = Prepared::new(&grid_query);
        let n = (360.0 / params.grid_yaw_step_deg).round().max(1.0) as usize;
        let yaws: Vec<f64> = (0..n)
            .map(|i| i as f64 * std::f64::consts::TAU / n as f64)
            .collect();
        let offsets = params.offsets();
        let step = params.step_m;
        let sweep_offsets = offsets
            .iter()
            .copied()
            .filter(|o| (o[0].abs() + o[1].abs() - step).abs() < 1e-9 || *o == [0.0, 0.0])
            .collect();
        let sweep_yaws = yaws.iter().copied().step_by(2).collect();
        Ok(Self {
            prepared: Prepared::new(query),
            grid_query,
            offsets,
            yaws,
            sweep_offsets,
            sweep_yaws,
            params,
            yaw,
            cache: Mutex::default(),
        })
    }

    /// The untranslated query (its bounds hold for every offset).
    pub fn prepared(&self) -> &Prepared {
        &self.prepared
    }

    pub fn params(&self) -> &OriginSearchParams {
        &self.params
    }

    /// The query translated by `offset`, snapped to the refinement lattice so
    /// that the same point always gives the same (cached) spatiogram.
    fn moved(&self, offset: [f64; 2]) -> Result<Arc<Prepared>> {
        let key = self.lattice_key(offset);
        if let Some(p) = self
            .cache
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .get(&key)
        {
            return Ok(p.clone());
        }
        let exact = self.snapped(offset);
        let p = Arc::new(self.prepared.translated([exact[0], 0.0, exact[1]])?);
        self.cache
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .insert(key, p.clone());
        Ok(p)
    }

    /// The refinement lattice's unit: the finest refinement spacing.
    fn lattice_unit(&self) -> f64 {
        self.params.step_m / f64::from(1u32 << self.params.refine_levels)
    }

    fn lattice_key(&self, offset: [f64; 2]) -> (i64, i64) {
        let unit = self.lattice_unit();
        (
            (offset[0] / unit).round() as i64,
            (offset[1] / unit).round() as i64,
        )
    }

    /// `offset` on the refinement lattice: the levels and the cached moved
    /// queries then name one offset by the same bits.
    fn snapped(&self, offset: [f64; 2]) -> [f64; 2] {
        let (key, unit) = (self.lattice_key(offset), self.lattice_unit());
        [key.0 as f64 * unit, key.1 as f64 * unit]
    }

    /// Offsets in the grid stage.
    pub fn grid_len(&self) -> usize {
        self.offsets.len()
    }

    /// A sparse grid stage: the zero offset and its 4 axis neighbours, every
    /// other yaw; a cheaper first estimate. At the zero offset alone (the same
    /// cost at the grid's yaws) it underrates a query whose origin is off: it
    /// lost 11.5 % of the exhaustive top-10 from a grid set of 128 on the rgY32
    /// population, against 7 % (BENCHMARKS.md, "Fleet scale").
    pub fn sweep(&self, candidate: &Prepared, similarity: SimilarityParams) -> f64 {
        self.grid_query
            .similarities_at_offsets(
                candidate,
                &self.sweep_yaws,
                &self.sweep_offsets,
                similarity,
                GRID,
            )
            .into_iter()
            .flatten()
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// Stage one: the best offset and yaw of the grid against `candidate` (its
    /// stand-in, when the grid runs on stand-ins).
    pub fn grid_best(&self, candidate: &Prepared, similarity: SimilarityParams) -> GridBest {
        let mut best = GridBest {
            similarity: f64::NEG_INFINITY,
            offset_m: [0.0, 0.0],
            yaw: 0.0,
        };
        let values = self.grid_query.similarities_at_offsets(
            candidate,
            &self.yaws,
            &self.offsets,
            similarity,
            GRID,
        );
        for (offset, values) in self.offsets.iter().zip(&values) {
            for (&yaw, &s) in self.yaws.iter().zip(values) {
                if s > best.similarity {
                    best = GridBest {
                        similarity: s,
                        offset_m: *offset,
                        yaw,
                    };
                }
            }
        }
        best
    }

    /// Stage two: offset and yaw refined jointly from `start` against `levels_on`
    /// (the candidate, or a stand-in), then the SPEC §6 yaw search at the best
    /// offset against the full `candidate`: its best is the score a top-k ranks
    /// by. Not a local zoom around the refined yaw (two batches instead of eight):
    /// that misses a higher peak elsewhere, and lost a landmark of 128 on the mixed
    /// stereo benchmark (BENCHMARKS.md, "Fleet scale").
    pub fn refine(
        &self,
        levels_on: &Prepared,
        candidate: &Prepared,
        start: GridBest,
        similarity: SimilarityParams,
    ) -> Result<OriginMatch> {
        // The levels only choose the offset (in f32, half the cost); the point they
        // settle on is evaluated again in f64 for the score.
        let best = self.refine_levels(levels_on, start, similarity, Precision::Coarse);
        let moved = self.moved(best.offset_m)?;
        let mut estimate = YawSearch::new(&moved, self.yaw)?
            .with_coarse_grid()
            .search(candidate, similarity, false);
        // a stand-in's similarity is not the candidate's: only the yaw search's counts
        if std::ptr::eq(levels_on, candidate) && self.params.refine_levels > 0 {
            let at_best = self.prepared.similarities_at_offsets(
                candidate,
                &[best.yaw],
                &[best.offset_m],
                similarity,
                Precision::Full,
            )[0][0];
            if at_best > estimate.best.similarity {
                estimate.best = Peak {
                    yaw: best.yaw.rem_euclid(std::f64::consts::TAU),
                    similarity: at_best,
                };
            }
        }
        Ok(OriginMatch {
            estimate,
            offset_m: best.offset_m,
        })
    }

    /// The refinement levels alone: offset and yaw refined jointly from `start`
    /// against `levels_on`, and the best point they evaluated. On a stand-in, in
    /// f32, a closer estimate of the score than the grid's at a fifth to a tenth
    /// of the full search's cost (the screened search's middle stage).
    pub fn refine_levels(
        &self,
        levels_on: &Prepared,
        start: GridBest,
        similarity: SimilarityParams,
        precision: Precision,
    ) -> GridBest {
        // (similarity, offset, yaw) of the best evaluation so far; the first
        // refinement level evaluates the start itself.
        let mut best = (f64::NEG_INFINITY, start.offset_m, start.yaw);
        let mut spacing = self.params.step_m;
        let mut yaw_step = self.params.grid_yaw_step_deg.to_radians();
        for _ in 0..self.params.refine_levels {
            spacing *= 0.5;
            yaw_step *= 0.5;
            let (centre, yaw) = (best.1, best.2);
            let yaws: Vec<f64> = (-2..=2).map(|k| yaw + f64::from(k) * yaw_step).collect();
            let offsets = [(0, 0), (-1, 0), (1, 0), (0, -1), (0, 1)].map(|(i, j)| {
                self.snapped([
                    centre[0] + f64::from(i) * spacing,
                    centre[1] + f64::from(j) * spacing,
                ])
            });
            let values = self
                .prepared
                .similarities_at_offsets(levels_on, &yaws, &offsets, similarity, precision);
            for (offset, values) in offsets.iter().zip(&values) {
                for (&y, &s) in yaws.iter().zip(values) {
                    if s > best.0 {
                        best = (s, *offset, y);
                    }
                }
            }
        }
        GridBest {
            similarity: best.0,
            offset_m: best.1,
            yaw: best.2,
        }
    }

    /// The origin offset (view-frame x, z) at which the query, turned by a known
    /// `yaw`, agrees best with `candidate`, and the similarity there: the grid's
    /// offsets at that yaw, then the refinement levels on the offset alone (full
    /// precision). A view of known yaw registered against an entry.
    pub fn offset_at_yaw(
        &self,
        candidate: &Prepared,
        yaw: f64,
        similarity: SimilarityParams,
    ) -> ([f64; 2], f64) {
        let mut best = ([0.0, 0.0], f64::NEG_INFINITY);
        let consider = |offsets: &[[f64; 2]], best: &mut ([f64; 2], f64)| {
            let values = self.prepared.similarities_at_offsets(
                candidate,
                &[yaw],
                offsets,
                similarity,
                Precision::Full,
            );
            for (offset, v) in offsets.iter().zip(&values) {
                if v[0] > best.1 {
                    *best = (*offset, v[0]);
                }
            }
        };
        consider(&self.offsets, &mut best);
        let mut spacing = self.params.step_m;
        for _ in 0..self.params.refine_levels {
            spacing *= 0.5;
            let c = best.0;
            let around = [(-1, 0), (1, 0), (0, -1), (0, 1)].map(|(i, j)| {
                self.snapped([c[0] + f64::from(i) * spacing, c[1] + f64::from(j) * spacing])
            });
            consider(&around, &mut best);
        }
        best
    }

    /// The yaw of a match found at `offset` from the channels in `keep` only (the
    /// cached moved query; [`yaw_on_channels`] for a query not searched).
    pub fn yaw_on_channels(
        &self,
        candidate: &Prepared,
        offset: [f64; 2],
        keep: &[usize],
        similarity: SimilarityParams,
    ) -> Result<YawEstimate> {
        let moved = self.moved(offset)?;
        on_channels(&moved, candidate, keep, self.yaw, similarity)
    }

    /// The best (offset, yaw) against one candidate, both stages on it as it is.
    pub fn search(
        &self,
        candidate: &Prepared,
        similarity: SimilarityParams,
    ) -> Result<OriginMatch> {
        self.refine(
            candidate,
            candidate,
            self.grid_best(candidate, similarity),
            similarity,
        )
    }
}

/// The SPEC §6 yaw search of `moved` against `entry` on the channels in `keep`.
fn on_channels(
    moved: &Prepared,
    entry: &Prepared,
    keep: &[usize],
    yaw: YawSearchParams,
    similarity: SimilarityParams,
) -> Result<YawEstimate> {
    Ok(YawSearch::new(&moved.only_channels(keep), yaw)?
        .with_coarse_grid()
        .search(&entry.only_channels(keep), similarity, false))
}

/// The yaw of `query`, moved by the origin `offset` a search found (view-frame x,
/// z), against `entry`, from the channels in `keep` only: chromaticity, say, when
/// luma follows the light's direction more than the landmark's (a landmark lit
/// from the other side matches best turned to put its lit side where the
/// enrolment's was). Ranking keeps the similarity of all channels.
pub fn yaw_on_channels(
    query: &Spatiogram,
    offset: [f64; 2],
    entry: &Prepared,
    keep: &[usize],
    yaw: YawSearchParams,
    similarity: SimilarityParams,
) -> Result<YawEstimate> {
    let moved = Prepared::new(&query.translated([offset[0], 0.0, offset[1]])?);
    on_channels(&moved, entry, keep, yaw, similarity)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::{Bin, Channel, Component, Gaussian, Mixture, Scheme};

    fn blob_spatiogram(centres: &[[f64; 3]]) -> Spatiogram {
        let blobs: Vec<_> = centres
            .iter()
            .map(|&c| (c, [0.01, 0.0, 0.0, 0.02, 0.0, 0.015]))
            .collect();
        spatiogram_of(&blobs)
    }

    /// One bin per (mean, covariance) blob, equally weighted, the same in every
    /// channel.
    pub(crate) fn spatiogram_of(blobs: &[([f64; 3], [f64; 6])]) -> Spatiogram {
        let bins: Vec<Bin> = blobs
            .iter()
            .enumerate()
            .map(|(i, &(mean, cov))| {
                let g = Gaussian::new(mean, cov).unwrap();
                let mixture = Mixture::new(vec![Component {
                    weight: 1.0,
                    gaussian: g,
                }])
                .unwrap();
                Bin::new(i as u16 * 3, 1.0 / blobs.len() as f64, mixture).unwrap()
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
    fn offsets_evaluated_together_equal_translated_queries() {
        let query = Prepared::new(&spatiogram_of(&[
            ([0.3, 0.2, 0.1], [0.02, 0.004, 0.0, 0.03, -0.002, 0.015]),
            ([-0.2, 0.6, 0.25], [0.01, 0.0, 0.003, 0.02, 0.0, 0.04]),
            ([0.05, 0.9, -0.3], [0.03, 0.0, 0.0, 0.01, 0.0, 0.02]),
        ]));
        let entry = Prepared::new(&blob_spatiogram(&[
            [0.25, 0.25, 0.0],
            [-0.1, 0.55, 0.3],
            [0.1, 0.85, -0.2],
        ]));
        // More offsets than one kernel call takes, and more yaws than one batch.
        let offsets: Vec<[f64; 2]> = (0..20)
            .map(|k| [0.05 * f64::from(k % 5) - 0.1, 0.1 * f64::from(k / 5) - 0.2])
            .chain([[0.0, 0.0]])
            .collect();
        let yaws: Vec<f64> = (0..11).map(|i| 0.6 * f64::from(i)).collect();
        let params = SimilarityParams::default();
        let together =
            query.similarities_at_offsets(&entry, &yaws, &offsets, params, Precision::Full);
        let coarse =
            query.similarities_at_offsets(&entry, &yaws, &offsets, params, Precision::Coarse);
        for (full, coarse) in together.iter().flatten().zip(coarse.iter().flatten()) {
            assert!(
                (full - coarse).abs() <= 1e-5,
                "f32 terms: {coarse} vs {full}"
            );
        }
        for (offset, values) in offsets.iter().zip(&together) {
            let moved = query.translated([offset[0], 0.0, offset[1]]).unwrap();
            let alone = moved.similarities_at(&entry, &yaws, params);
            for (a, b) in values.iter().zip(&alone) {
                assert!((a - b).abs() <= 1e-12, "offset {offset:?}: {a} vs {b}");
                if *offset == [0.0, 0.0] {
                    assert_eq!(a.to_bits(), b.to_bits(), "the zero offset is exact");
                }
            }
        }
        // Some offsets score differently, so the comparison above has teeth.
        assert!((together[0][0] - together[19][0]).abs() > 1e-3);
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

        let other = blob_spatiogram(&[[0.1, 0.1, 0.1], [0.3, 0.3, -0.2]]);
        let entries = crate::Entries::new(&[(0u32, &entry), (1u32, &other)]);
        let params = crate::TopKParams {
            k: 1,
            ..crate::TopKParams::default()
        };
        let top = entries
            .rank(&rotated, &params, Some(OriginSearchParams::default()))
            .unwrap();
        assert_eq!(top.len(), 1);
        assert_eq!(top[0].found.id, 0);
    }
}
