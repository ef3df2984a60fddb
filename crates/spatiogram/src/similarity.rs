//! Similarity of spatiograms (SPEC §5): ψ, ψᵐᵐ, ρ_c, ρ, ρ̂ and the rotation-free
//! upper bounds used to prune top-k search.
//!
//! Everything is evaluated on [`Prepared`], a flat copy of a spatiogram with the
//! per-component terms (|Σ|^¼, eigen-bounds) computed once. There is one kernel for
//! ψ; the public functions on [`Spatiogram`] prepare their arguments and call it.

use super::error::{Result, SpatiogramError};
use super::kernel::{
    self, merge_join, psi_mm, PBin, PBoundTerms, PChannel, PComp, RhoCall, Shifts, YawBatch,
    EXP_CUTOFF, LANES, MAX_SHIFTS,
};
use super::model::Spatiogram;
use super::scheme::Scheme;
use super::sym3;

/// Relative inflation of the bounds so round-off can never put them below the exact value.
const BOUND_SLACK: f64 = 1e-9;

/// How per-channel similarities ρ_c combine into ρ.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Combine {
    /// Mean over the scheme's channels (*default*).
    #[default]
    Mean,
    /// Product over channels (stricter: every channel must agree).
    Product,
}

/// Which similarity ranks: ρ itself, ρ̂ = ρ(h,h')/√(ρ(h,h)ρ(h',h')), or ρ̂
/// weighted by the plain colour histograms' agreement.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Measure {
    /// ρ̂: 1 for identical spatiograms also when bins are mixtures (SPEC §5's
    /// default; the paper recipe's).
    #[default]
    Normalized,
    /// ρ as the paper defines it.
    Raw,
    /// ρ̂ · √B, B the Bhattacharyya coefficient of the two colour histograms
    /// (`Σ_b √(n_b n'_b)` per channel, combined like ρ): the spatiogram with
    /// every ψ = 1. In ρ a bin's colour agreement is multiplied by its spatial
    /// one, so a lookalike whose shapes agree better outranks the right landmark
    /// whose colours agree better (raw pairs: beacon_tower_blue taken for
    /// beacon_tower in 5 of 8 queries); √B gives colour a say of its own. Yaw-
    /// and translation-invariant, so yaw, confidence and the origin found are
    /// those of ρ̂; 1 for identical spatiograms, ≤ ρ̂ always (BENCHMARKS.md,
    /// "Colour-weighted ranking").
    ColourWeighted,
}

crate::named_enum!(Combine { Mean => "mean", Product => "product" });
crate::named_enum!(Measure {
    Normalized => "normalized",
    Raw => "raw",
    ColourWeighted => "colour_weighted",
});

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SimilarityParams {
    pub measure: Measure,
    pub combine: Combine,
}

/// The float type ψ's terms are computed in (the sums are f64 either way).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Precision {
    /// f64: every similarity a caller is shown, and every score.
    #[default]
    Full,
    /// f32, twice the lanes per vector register, relative error about 1e-5: for
    /// stages that only rank candidates for a later full search.
    Coarse,
}

/// A spatiogram compiled for fast repeated comparison.
#[derive(Debug, Clone)]
pub struct Prepared {
    scheme: Scheme,
    points: u64,
    pub(crate) channels: Vec<PChannel>,
}

/// Rotation-free bound on ψ(R p, p') for every yaw R (see `Prepared::upper_bound`).
#[inline]
fn psi_bound(a: &PBoundTerms, b: &PBoundTerms) -> f64 {
    let ratio = 2.0 * a.det6 * b.det6 / (a.det3 + b.det3);
    let prefactor = ratio * ratio.sqrt();
    let dy2 = (a.height - b.height).powi(2);
    let dr2 = (a.radius - b.radius).powi(2);
    let exponent = 0.25
        * f64::max(
            (dy2 + dr2) / (a.lambda_max + b.lambda_max),
            dy2 / (a.cov_yy + b.cov_yy),
        );
    if -exponent < EXP_CUTOFF {
        return 0.0;
    }
    (prefactor * (-exponent).exp()).min(1.0)
}

impl Prepared {
    pub fn new(h: &Spatiogram) -> Self {
        Self::prepare(h, true)
    }

    /// For a descriptor that is only scored (the full search of a screened query):
    /// the same similarities, without the pairwise bound's per-component terms
    /// (eigenvalues and roots, nearly half of [`Prepared::new`]'s time). Its
    /// [`Prepared::upper_bound`] falls back to the Cauchy–Schwarz terms, still a
    /// bound.
    pub fn without_bounds(h: &Spatiogram) -> Self {
        Self::prepare(h, false)
    }

    fn prepare(h: &Spatiogram, with_bounds: bool) -> Self {
        let channels = h
            .channels()
            .iter()
            .map(|channel| {
                let mut out = PChannel::default();
                for bin in channel.bins() {
                    let start = out.comps.len() as u32;
                    for c in bin.mixture().components() {
                        let (mu, cov) = (c.gaussian.mean_array(), c.gaussian.cov_upper());
                        out.comps.push(PComp::new(c.weight, mu, cov));
                        if with_bounds {
                            let det3 = sym3::det(&cov).max(f64::MIN_POSITIVE).cbrt();
                            out.bounds.push(PBoundTerms {
                                det6: det3.sqrt(),
                                det3,
                                lambda_max: sym3::eigenvalues(&cov)[0] * (1.0 + BOUND_SLACK),
                                cov_yy: cov[sym3::YY],
                                height: mu[1],
                                radius: mu[0].hypot(mu[2]),
                            });
                        }
                    }
                    let end = out.comps.len() as u32;
                    let comps = &out.comps[start as usize..end as usize];
                    let self_psi = psi_mm(comps, comps);
                    out.self_rho += bin.n() * self_psi;
                    out.bins.push(PBin {
                        index: bin.index(),
                        sqrt_n: bin.n().sqrt(),
                        sqrt_n_self: (bin.n() * self_psi).sqrt(),
                        start,
                        end,
                    });
                }
                // long-lived (the registry's index holds one per landmark): no slack
                out.bins.shrink_to_fit();
                out.comps.shrink_to_fit();
                out.bounds.shrink_to_fit();
                out
            })
            .collect();
        Self {
            scheme: h.scheme().clone(),
            points: h.points(),
            channels,
        }
    }

    /// The prepared form of `h.translated(offset)` without preparing it again:
    /// the means move (as [`Spatiogram::translated`] moves them) and the bound
    /// terms that depend on them follow; everything else is translation-invariant
    /// and kept. The origin search makes one per offset it visits.
    pub fn translated(&self, offset: [f64; 3]) -> Result<Prepared> {
        if !offset.iter().all(|v| v.is_finite()) {
            return Err(SpatiogramError::invalid("offset", "must be finite"));
        }
        let mut out = self.clone();
        for channel in &mut out.channels {
            for c in &mut channel.comps {
                c.mu = std::array::from_fn(|i| c.mu[i] + offset[i]);
            }
            for (c, b) in channel.comps.iter().zip(&mut channel.bounds) {
                b.height = c.mu[1];
                b.radius = c.mu[0].hypot(c.mu[2]);
            }
        }
        Ok(out)
    }

    pub fn scheme(&self) -> &Scheme {
        &self.scheme
    }

    pub fn points(&self) -> u64 {
        self.points
    }

    /// The same spatiogram with only the channels in `keep` (in their order): a
    /// similarity of some channels only. Two spatiograms compared this way must
    /// keep the same channels. Dropped rather than emptied, so a product over
    /// channels is not 0 for the channels left out.
    pub fn only_channels(&self, keep: &[usize]) -> Prepared {
        let channels = self
            .channels
            .iter()
            .enumerate()
            .filter(|(c, _)| keep.contains(c))
            .map(|(_, ch)| ch.clone())
            .collect();
        Prepared {
            scheme: self.scheme.clone(),
            points: self.points,
            channels,
        }
    }

    /// Number of Gaussian components over all bins (a measure of evaluation cost).
    pub fn component_count(&self) -> usize {
        self.channels.iter().map(|c| c.comps.len()).sum()
    }

    /// Approximate heap bytes held (for the registry's memory accounting).
    pub fn heap_bytes(&self) -> usize {
        self.channels
            .iter()
            .map(|c| {
                c.bins.capacity() * std::mem::size_of::<PBin>()
                    + c.comps.capacity() * std::mem::size_of::<PComp>()
                    + c.bounds.capacity() * std::mem::size_of::<PBoundTerms>()
            })
            .sum::<usize>()
            + self.channels.capacity() * std::mem::size_of::<PChannel>()
    }

    /// Similarity of `R_l self` against `other` for each yaw of the batch.
    pub(crate) fn similarity_lanes(
        &self,
        other: &Prepared,
        batch: &YawBatch,
        params: SimilarityParams,
        precision: Precision,
    ) -> [f64; LANES] {
        let mut out = [[0.0; LANES]; 1];
        let shifts = Shifts::none();
        self.shifted_similarity_lanes(other, batch, &shifts, params, precision, &mut out);
        out[0]
    }

    /// `out[k][l]`: similarity of `R_l self + shift_k` against `other`.
    fn shifted_similarity_lanes(
        &self,
        other: &Prepared,
        batch: &YawBatch,
        shifts: &Shifts,
        params: SimilarityParams,
        precision: Precision,
        out: &mut [[f64; LANES]],
    ) {
        let channels = self.channels.len();
        let mut rho_c = [[0.0; LANES]; MAX_CHANNELS * MAX_SHIFTS];
        let rho_c = &mut rho_c[..channels * shifts.len()];
        let call = RhoCall {
            a: &self.channels,
            b: &other.channels,
            batch,
            shifts,
        };
        match precision {
            Precision::Full => kernel::rho_lanes::<f64>(&call, rho_c),
            Precision::Coarse => kernel::rho_lanes::<f32>(&call, rho_c),
        }
        let measure = self.measure_of(other, params);
        for (per_shift, values) in rho_c.chunks_exact(channels.max(1)).zip(out.iter_mut()) {
            *values = std::array::from_fn(|l| {
                measure.apply(combine_channels(
                    params.combine,
                    per_shift.iter().map(|c| c[l]),
                ))
            });
        }
    }

    /// ρ or ρ̂ of `self` translated by each of `offsets` (x, z in its own frame,
    /// as [`Prepared::translated`]) and turned by each of `yaws`, against `other`:
    /// `out[k][i]` for offset k and yaw i. Equal to translating and then calling
    /// [`Prepared::similarities_at`] up to round-off (to the bit at the zero
    /// offset), and cheaper: the offsets share everything ψ needs but the mean
    /// difference (the origin search's grid and refinement levels).
    pub fn similarities_at_offsets(
        &self,
        other: &Prepared,
        yaws: &[f64],
        offsets: &[[f64; 2]],
        params: SimilarityParams,
        precision: Precision,
    ) -> Vec<Vec<f64>> {
        let mut out = vec![Vec::with_capacity(yaws.len()); offsets.len()];
        for (group, rows) in offsets.chunks(MAX_SHIFTS).zip(out.chunks_mut(MAX_SHIFTS)) {
            for chunk in yaws.chunks(LANES) {
                let batch = YawBatch::new(chunk);
                let mut values = [[0.0; LANES]; MAX_SHIFTS];
                self.shifted_similarity_lanes(
                    other,
                    &batch,
                    &Shifts::new(&batch, group),
                    params,
                    precision,
                    &mut values,
                );
                for (row, v) in rows.iter_mut().zip(&values) {
                    row.extend_from_slice(&v[..chunk.len()]);
                }
            }
        }
        out
    }

    /// Per channel, each occupied bin's Cauchy–Schwarz term `√(n_b ψᵐᵐ_b(m, m))`,
    /// in bin order.
    pub fn cs_terms_per_channel(&self) -> Vec<Vec<f64>> {
        self.channels
            .iter()
            .map(|c| c.bins.iter().map(|b| b.sqrt_n_self).collect())
            .collect()
    }

    /// ρ_c(h, h) of each channel.
    pub fn self_rho_per_channel(&self) -> Vec<f64> {
        self.channels.iter().map(|c| c.self_rho).collect()
    }

    /// Self-similarity ρ(h, h) under a combiner (rotation invariant).
    pub fn self_similarity(&self, combine: Combine) -> f64 {
        combine_channels(combine, self.channels.iter().map(|c| c.self_rho))
    }

    /// ρ or ρ̂ of `self` against `other` as they stand (no rotation). Schemes must
    /// match; callers that hold `Prepared` values of one scheme skip the check.
    pub fn similarity(&self, other: &Prepared, params: SimilarityParams) -> f64 {
        let mut rho_c = [0.0; MAX_CHANNELS];
        let rho_c = &mut rho_c[..self.channels.len()];
        kernel::rho_single(&self.channels, &other.channels, rho_c);
        let rho = combine_channels(params.combine, rho_c.iter().copied());
        self.finish(other, rho, params)
    }

    /// Similarity of `R_y(yaw)·self` against `other`.
    pub fn similarity_at(&self, other: &Prepared, yaw: f64, params: SimilarityParams) -> f64 {
        self.similarity_lanes(other, &YawBatch::new(&[yaw]), params, Precision::Full)[0]
    }

    /// Similarity of `R_y(yaw)·self` against `other` for each of `yaws` (radians),
    /// evaluated by the vectorised kernel eight yaws at a time; each value equals
    /// [`Prepared::similarity_at`] at that yaw. For searches beyond [`super::YawSearch`]
    /// (e.g. over the origin as well as the yaw).
    pub fn similarities_at(
        &self,
        other: &Prepared,
        yaws: &[f64],
        params: SimilarityParams,
    ) -> Vec<f64> {
        let mut out = Vec::with_capacity(yaws.len());
        for chunk in yaws.chunks(LANES) {
            let values =
                self.similarity_lanes(other, &YawBatch::new(chunk), params, Precision::Full);
            out.extend_from_slice(&values[..chunk.len()]);
        }
        out
    }

    /// Turn a combined ρ into the requested measure.
    pub(crate) fn finish(&self, other: &Prepared, rho: f64, params: SimilarityParams) -> f64 {
        self.measure_of(other, params).apply(rho)
    }

    /// What turns this pair's ρ into `params.measure` (the same at every yaw and
    /// offset: computed once where many ρ of one pair are finished).
    pub(crate) fn measure_of(&self, other: &Prepared, params: SimilarityParams) -> Finish {
        let normalized = || {
            let norm = (self.self_similarity(params.combine)
                * other.self_similarity(params.combine))
            .sqrt();
            if norm > 0.0 {
                Finish::Normalize {
                    inverse_norm: 1.0 / norm,
                    colour: 1.0,
                }
            } else {
                Finish::Zero
            }
        };
        match params.measure {
            Measure::Raw => Finish::Raw,
            Measure::Normalized => normalized(),
            Measure::ColourWeighted => match normalized() {
                Finish::Normalize { inverse_norm, .. } => Finish::Normalize {
                    inverse_norm,
                    colour: self.histogram_similarity(other, params.combine).sqrt(),
                },
                other => other,
            },
        }
    }

    /// The Bhattacharyya coefficient of the two colour histograms, `Σ_b √(n_b n'_b)`
    /// per channel, combined over channels (rotation and translation invariant).
    pub fn histogram_similarity(&self, other: &Prepared, combine: Combine) -> f64 {
        let mut per_channel = [0.0; MAX_CHANNELS];
        let n = self.channels.len().min(other.channels.len());
        for ((a, b), slot) in self
            .channels
            .iter()
            .zip(&other.channels)
            .zip(&mut per_channel)
        {
            merge_join(a, b, |ba, bb| *slot += ba.sqrt_n * bb.sqrt_n);
        }
        combine_channels(combine, per_channel[..n].iter().map(|v| v.min(1.0)))
    }

    /// Cauchy–Schwarz bound of SPEC §5: for every yaw R,
    /// `ρ_c(R h, h') ≤ Σ_b √(n_b n'_b) √(ψᵐᵐ_b(m,m) ψᵐᵐ_b(m',m'))`. O(bins).
    pub fn upper_bound_cs(&self, other: &Prepared, params: SimilarityParams) -> f64 {
        let mut per_channel = [0.0; MAX_CHANNELS];
        for ((a, b), slot) in self
            .channels
            .iter()
            .zip(&other.channels)
            .zip(per_channel.iter_mut())
        {
            merge_join(a, b, |ba, bb| *slot += ba.sqrt_n_self * bb.sqrt_n_self);
        }
        let rho = combine_channels(
            params.combine,
            per_channel[..self.channels.len()].iter().copied(),
        );
        self.finish(other, rho * (1.0 + BOUND_SLACK), params)
    }

    /// A tighter rotation-free bound: per component pair, ψ(R p, p') ≤
    /// (GM/AM of |Σ|^⅓, |Σ'|^⅓)^{3/2} · exp(−¼ max(‖Δ‖²/(λmax+λ'max), Δy²/(Σyy+Σ'yy)))
    /// with ‖Δ‖² ≥ Δy² + (r − r')² for any yaw (r = distance of the mean from the
    /// yaw axis); per bin the smaller of this and the Cauchy–Schwarz term is kept.
    /// Costs about one ρ evaluation without the 3×3 solves.
    pub fn upper_bound(&self, other: &Prepared, params: SimilarityParams) -> f64 {
        self.upper_bound_until(other, params, f64::NEG_INFINITY)
    }

    /// [`Prepared::upper_bound`], but it may stop early with a value that is still an
    /// upper bound and already below `stop_below`: bins not yet visited count with
    /// their Cauchy–Schwarz term, which the pairwise term never exceeds. A search
    /// that only asks "is the bound below the k-th score?" gets the same answer and
    /// skips most of the work on the candidates it prunes.
    pub(crate) fn upper_bound_until(
        &self,
        other: &Prepared,
        params: SimilarityParams,
        stop_below: f64,
    ) -> f64 {
        let n = self.channels.len();
        let mut cs_left = [0.0; MAX_CHANNELS];
        for ((a, b), slot) in self.channels.iter().zip(&other.channels).zip(&mut cs_left) {
            merge_join(a, b, |ba, bb| *slot += ba.sqrt_n_self * bb.sqrt_n_self);
        }
        let measure = self.measure_of(other, params);
        let bound = |per_channel: &[f64]| {
            let rho = combine_channels(params.combine, per_channel.iter().copied());
            measure.apply(rho * (1.0 + BOUND_SLACK))
        };
        let mut done = [0.0; MAX_CHANNELS];
        for (c, (a, b)) in self.channels.iter().zip(&other.channels).enumerate() {
            let mut stopped = None;
            merge_join(a, b, |ba, bb| {
                if stopped.is_some() {
                    return;
                }
                let cs = ba.sqrt_n_self * bb.sqrt_n_self;
                if a.bounds.is_empty() || b.bounds.is_empty() {
                    // no pairwise terms (`without_bounds`): Cauchy–Schwarz stands
                    done[c] += cs;
                    cs_left[c] -= cs;
                    return;
                }
                let (ra, rb) = (
                    ba.start as usize..ba.end as usize,
                    bb.start as usize..bb.end as usize,
                );
                let mut pairs = 0.0;
                for (ca, ta) in a.comps[ra.clone()].iter().zip(&a.bounds[ra.clone()]) {
                    let mut row = 0.0;
                    for (cb, tb) in b.comps[rb.clone()].iter().zip(&b.bounds[rb.clone()]) {
                        row += cb.w * psi_bound(ta, tb);
                    }
                    pairs += ca.w * row;
                }
                done[c] += cs.min(ba.sqrt_n * bb.sqrt_n * pairs);
                cs_left[c] -= cs;
                if stop_below == f64::NEG_INFINITY {
                    return; // the whole bound was asked for
                }
                // round-off in the running sums is far below BOUND_SLACK
                let partial: [f64; MAX_CHANNELS] =
                    std::array::from_fn(|k| done[k] + cs_left[k].max(0.0));
                let value = bound(&partial[..n]);
                if value < stop_below {
                    stopped = Some(value);
                }
            });
            if let Some(value) = stopped {
                return value;
            }
            cs_left[c] = 0.0;
        }
        bound(&done[..n])
    }
}

/// A pair's measure, ready to apply to its ρ ([`Prepared::measure_of`]).
#[derive(Debug, Clone, Copy)]
pub(crate) enum Finish {
    Raw,
    /// `min(ρ / norm, 1) · colour`.
    Normalize {
        inverse_norm: f64,
        colour: f64,
    },
    /// A side with ρ(h, h) = 0 (no occupied bins).
    Zero,
}

impl Finish {
    #[inline]
    pub(crate) fn apply(self, rho: f64) -> f64 {
        match self {
            Finish::Raw => rho,
            Finish::Normalize {
                inverse_norm,
                colour,
            } => (rho * inverse_norm).min(1.0) * colour,
            Finish::Zero => 0.0,
        }
    }
}

/// Upper limit on channels per scheme, so per-channel scratch lives on the stack.
pub(crate) const MAX_CHANNELS: usize = 8;

pub(crate) fn combine_channels(
    combine: Combine,
    values: impl ExactSizeIterator<Item = f64>,
) -> f64 {
    let n = values.len();
    if n == 0 {
        return 0.0;
    }
    match combine {
        Combine::Mean => values.sum::<f64>() / n as f64,
        Combine::Product => values.product(),
    }
}

/// ρ_c(a, b) per channel, as given (no rotation).
pub fn rho_channels(a: &Spatiogram, b: &Spatiogram) -> Result<Vec<f64>> {
    a.scheme().ensure_same(b.scheme())?;
    let (pa, pb) = (Prepared::new(a), Prepared::new(b));
    let mut out = vec![0.0; a.channels().len()];
    kernel::rho_single(&pa.channels, &pb.channels, &mut out);
    Ok(out)
}

/// ρ or ρ̂ of two spatiograms as given (no rotation).
pub fn similarity(a: &Spatiogram, b: &Spatiogram, params: SimilarityParams) -> Result<f64> {
    a.scheme().ensure_same(b.scheme())?;
    Ok(Prepared::new(a).similarity(&Prepared::new(b), params))
}

/// The rotation-free upper bound on `max over yaw of similarity(R a, b)`.
pub fn upper_bound(a: &Spatiogram, b: &Spatiogram, params: SimilarityParams) -> Result<f64> {
    a.scheme().ensure_same(b.scheme())?;
    Ok(Prepared::new(a).upper_bound(&Prepared::new(b), params))
}
