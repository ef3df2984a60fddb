//! A screen: a cheap upper bound on a candidate's similarity under every yaw and
//! every horizontal offset of the query's origin, so a top-k can rank thousands of
//! candidates in milliseconds, search only the best, and prove when it may stop.
//!
//! The bound follows from the Bhattacharyya coefficient never decreasing under a
//! coarse-graining (the data-processing inequality): for two Gaussians,
//! ψ(p, p') ≤ BC(p_y, p'_y) ≤ Σ_s √(q_s q'_s), where q_s is the mass of p's height
//! (y) marginal in height slab s. Rotations about the vertical and horizontal
//! translations leave the height marginal alone, so the bound holds for all of
//! them. Summed over a bin's mixture pairs it factorises,
//! ψᵐᵐ_b ≤ Σ_s (Σ_i α_i √q_is)(Σ_j α'_j √q'_js), and over bins,
//! ρ_c ≤ Σ_{b,s} (√n_b A_bs)(√n'_b A'_bs): a dot product of two sparse vectors
//! computed once per spatiogram. Combined over channels and normalised by the
//! (exact) self-similarities like ρ̂, it bounds every similarity the yaw search
//! and the origin search can report.

use super::model::Spatiogram;
use super::similarity::{combine_channels, Measure, Prepared, SimilarityParams};

/// Height slabs of the screen (metres, in the view frame: y up from the origin).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScreenParams {
    pub slab_m: f64,
    /// Mass below `low_m` counts in the first slab, above `high_m` in the last.
    pub low_m: f64,
    pub high_m: f64,
}

impl Default for ScreenParams {
    /// 10 cm slabs from 1.5 m below to 2.5 m above the origin.
    fn default() -> Self {
        Self {
            slab_m: 0.1,
            low_m: -1.5,
            high_m: 2.5,
        }
    }
}

impl ScreenParams {
    pub fn slabs(&self) -> usize {
        (((self.high_m - self.low_m) / self.slab_m).round() as usize).clamp(1, 255)
    }
}

/// Relative slack on every bound: the values are stored in f32 and summed in f32.
const SLACK: f64 = 1e-3;
/// Cells below this value are not stored; every bin keeps the sum of its column
/// (stored cells and dropped ones) so the dropped cells' share can be bounded.
const DROP_BELOW: f64 = 1e-6;
/// The CDF approximation's relative error is below 1.2e-7: masses are inflated by
/// more than that, so a computed bound is never below the true one.
const MASS_INFLATION: f64 = 1.0 + 1e-6;

/// erfc(x) with a fractional error below 1.2e-7 everywhere (Numerical Recipes'
/// Chebyshev fit), so tail masses keep their relative precision.
fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let poly = -z * z - 1.265_512_23
        + t * (1.000_023_68
            + t * (0.374_091_96
                + t * (0.096_784_18
                    + t * (-0.186_288_06
                        + t * (0.278_868_07
                            + t * (-1.135_203_98
                                + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77))))))));
    let r = t * poly.exp();
    if x >= 0.0 {
        r
    } else {
        2.0 - r
    }
}

/// The mass of N(0, 1) in `[a, b]` (`a ≤ b`, either may be infinite), computed on
/// the side of the tail it lies in so small masses stay accurate.
fn normal_mass(a: f64, b: f64) -> f64 {
    let upper_tail = |x: f64| 0.5 * erfc(x / std::f64::consts::SQRT_2);
    let mass = if a >= 0.0 {
        upper_tail(a) - upper_tail(b)
    } else if b <= 0.0 {
        upper_tail(-b) - upper_tail(-a)
    } else {
        1.0 - upper_tail(-a) - upper_tail(b)
    };
    mass.max(0.0)
}

/// One occupied bin of a screen: its index, its Cauchy–Schwarz term
/// `√(n_b ψᵐᵐ_b(m, m))`, `√n_b` (for the colour histograms' agreement of the
/// colour-weighted measure) and where its slab cells end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScreenBin {
    pub index: u16,
    pub cs: f32,
    pub sqrt_n: f32,
    /// Σ over all slabs (kept or dropped) of the bin's column.
    pub column_sum: f32,
    pub cells_end: u32,
}

/// One spatiogram's screen: per occupied bin, the nonzero `√n_b A_bs` cells (slab,
/// value) and the bin's Cauchy–Schwarz term, and its exact per-channel
/// self-similarities ρ_c(h, h). Per bin the smaller of the two bounds counts, so
/// the screen is never looser than the Cauchy–Schwarz bound.
#[derive(Debug, Clone, PartialEq)]
pub struct Screen {
    scheme: String,
    /// `bins[bin_ends[c - 1]..bin_ends[c]]` belong to channel c.
    bin_ends: Vec<u32>,
    bins: Vec<ScreenBin>,
    cells: Vec<(u8, f32)>,
    self_rho: Vec<f64>,
}

impl Screen {
    /// The screen of `s`, whose prepared form gives the self-similarities.
    pub fn new(s: &Spatiogram, prepared: &Prepared, params: &ScreenParams) -> Self {
        let slabs = params.slabs();
        let (mut bins, mut cells, mut bin_ends) = (Vec::new(), Vec::new(), Vec::new());
        let mut column = vec![0.0f64; slabs];
        for (channel, cs_terms) in s.channels().iter().zip(prepared.cs_terms_per_channel()) {
            for (bin, cs) in channel.bins().iter().zip(cs_terms) {
                column.iter_mut().for_each(|v| *v = 0.0);
                for k in bin.mixture().components() {
                    let mu = k.gaussian.mean_array()[1];
                    let sigma = k.gaussian.cov_upper()[3].sqrt();
                    for (slab, v) in column.iter_mut().enumerate() {
                        let edge = |i: usize| params.low_m + i as f64 * params.slab_m;
                        let a = if slab == 0 {
                            f64::NEG_INFINITY
                        } else {
                            (edge(slab) - mu) / sigma
                        };
                        let b = if slab + 1 == slabs {
                            f64::INFINITY
                        } else {
                            (edge(slab + 1) - mu) / sigma
                        };
                        *v += k.weight * (normal_mass(a, b) * MASS_INFLATION).sqrt();
                    }
                }
                let scale = bin.n().sqrt();
                let mut column_sum = 0.0;
                for (slab, v) in column.iter().enumerate() {
                    let value = scale * v;
                    column_sum += value;
                    if value >= DROP_BELOW {
                        // rounded up, so the stored value is never below the true one
                        cells.push((slab as u8, round_up(value)));
                    }
                }
                bins.push(ScreenBin {
                    index: bin.index(),
                    cs: round_up(cs),
                    sqrt_n: round_up(scale),
                    column_sum: round_up(column_sum * (1.0 + 1e-6)),
                    cells_end: cells.len() as u32,
                });
            }
            bin_ends.push(bins.len() as u32);
        }
        Self {
            scheme: s.scheme().name().to_string(),
            bin_ends,
            bins,
            cells,
            self_rho: prepared.self_rho_per_channel(),
        }
    }

    /// Rebuild from stored parts (see [`Screen::parts`]); `None` if they do not fit.
    pub fn from_parts(
        scheme: String,
        bin_ends: Vec<u32>,
        bins: Vec<ScreenBin>,
        cells: Vec<(u8, f32)>,
        self_rho: Vec<f64>,
    ) -> Option<Self> {
        let fits = bin_ends.len() == self_rho.len()
            && bin_ends.windows(2).all(|w| w[0] <= w[1])
            && bin_ends.last().is_none_or(|&e| e as usize == bins.len())
            && bins.windows(2).all(|w| w[0].cells_end <= w[1].cells_end)
            && bins
                .last()
                .is_none_or(|b| b.cells_end as usize == cells.len())
            && bins.iter().all(|b| {
                b.cs.is_finite()
                    && b.cs >= 0.0
                    && b.sqrt_n.is_finite()
                    && b.sqrt_n >= 0.0
                    && b.column_sum.is_finite()
            })
            && self_rho.iter().all(|v| v.is_finite() && *v >= 0.0)
            && cells.iter().all(|c| c.1.is_finite() && c.1 >= 0.0);
        fits.then_some(Self {
            scheme,
            bin_ends,
            bins,
            cells,
            self_rho,
        })
    }

    /// The stored parts: scheme name, channel ends, bins, cells, self-similarities.
    #[allow(clippy::type_complexity)]
    pub fn parts(&self) -> (&str, &[u32], &[ScreenBin], &[(u8, f32)], &[f64]) {
        (
            &self.scheme,
            &self.bin_ends,
            &self.bins,
            &self.cells,
            &self.self_rho,
        )
    }

    pub fn scheme(&self) -> &str {
        &self.scheme
    }

    pub fn heap_bytes(&self) -> usize {
        self.cells.capacity() * std::mem::size_of::<(u8, f32)>()
            + self.bins.capacity() * std::mem::size_of::<ScreenBin>()
            + self.bin_ends.capacity() * 4
            + self.self_rho.capacity() * 8
            + self.scheme.capacity()
    }
}

/// The nearest f32 at or above `v`.
fn round_up(v: f64) -> f32 {
    let f = v as f32;
    if f64::from(f) >= v {
        f
    } else {
        f32::from_bits(f.to_bits() + 1)
    }
}

/// The nearest f32 at or below `v` (≥ 0).
fn round_down(v: f64) -> f32 {
    let f = v as f32;
    if f64::from(f) <= v || f <= 0.0 {
        f
    } else {
        f32::from_bits(f.to_bits() - 1)
    }
}

/// A query's screen spread out densely, to bound many candidates against it.
#[derive(Debug, Clone)]
pub struct ScreenQuery {
    scheme: String,
    slabs: usize,
    /// Per channel: `[bin · slabs + slab]` values, `[bin]` Cauchy–Schwarz terms,
    /// `√n_b` and column sums.
    cells: Vec<Vec<f32>>,
    cs: Vec<Vec<f32>>,
    sqrt_n: Vec<Vec<f32>>,
    sums: Vec<Vec<f32>>,
    self_rho: Vec<f64>,
    similarity: SimilarityParams,
}

impl ScreenQuery {
    pub fn new(query: &Screen, params: &ScreenParams, similarity: SimilarityParams) -> Self {
        let slabs = params.slabs();
        let (mut cells, mut cs, mut sqrt_n, mut sums) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut first_bin = 0usize;
        for &end in &query.bin_ends {
            let bins = &query.bins[first_bin..end as usize];
            let len = bins.last().map_or(0, |b| usize::from(b.index) + 1);
            let (mut v, mut c, mut n, mut m) = (
                vec![0.0f32; len * slabs],
                vec![0.0f32; len],
                vec![0.0f32; len],
                vec![0.0f32; len],
            );
            let mut start = if first_bin == 0 {
                0
            } else {
                query.bins[first_bin - 1].cells_end as usize
            };
            for b in bins {
                c[usize::from(b.index)] = b.cs;
                n[usize::from(b.index)] = b.sqrt_n;
                m[usize::from(b.index)] = b.column_sum;
                for &(slab, value) in &query.cells[start..b.cells_end as usize] {
                    v[usize::from(b.index) * slabs + usize::from(slab)] = value;
                }
                start = b.cells_end as usize;
            }
            cells.push(v);
            cs.push(c);
            sqrt_n.push(n);
            sums.push(m);
            first_bin = end as usize;
        }
        Self {
            scheme: query.scheme.clone(),
            slabs,
            cells,
            cs,
            sqrt_n,
            sums,
            self_rho: query.self_rho.clone(),
            similarity,
        }
    }

    /// An upper bound on the similarity (in this query's measure) of any yaw and
    /// horizontal offset of the query against `candidate`; `None` for another
    /// scheme (not comparable).
    pub fn bound(&self, candidate: &Screen) -> Option<f64> {
        if candidate.scheme != self.scheme {
            return None;
        }
        let mut per_channel = [0.0f64; super::similarity::MAX_CHANNELS];
        let mut histogram = [0.0f64; super::similarity::MAX_CHANNELS];
        let channels = self.cells.len().min(candidate.bin_ends.len());
        let (mut bin, mut cell) = (0usize, 0usize);
        for (c, total) in per_channel.iter_mut().enumerate().take(channels) {
            let (q, qcs, qsum) = (&self.cells[c], &self.cs[c], &self.sums[c]);
            let mut sum = 0.0f32;
            let mut colour = 0.0f32;
            for b in &candidate.bins[bin..candidate.bin_ends[c] as usize] {
                let i = usize::from(b.index);
                let end = b.cells_end as usize;
                if let Some(&cs) = qcs.get(i) {
                    colour += self.sqrt_n[c][i] * b.sqrt_n;
                    if cs > 0.0 {
                        let row = &q[i * self.slabs..(i + 1) * self.slabs];
                        let dot: f32 = candidate.cells[cell..end]
                            .iter()
                            .map(|&(slab, v)| row[usize::from(slab)] * v)
                            .sum();
                        // cells either side dropped add at most this much
                        let dropped = DROP_BELOW as f32 * (qsum[i] + b.column_sum);
                        sum += (dot + dropped).min(cs * b.cs);
                    }
                }
                cell = end;
            }
            *total = f64::from(sum);
            histogram[c] = f64::from(colour);
            bin = candidate.bin_ends[c] as usize;
        }
        let own = combine_channels(self.similarity.combine, candidate.self_rho.iter().copied());
        Some(self.finish(&per_channel[..channels], &histogram[..channels], own))
    }

    /// The bound in this query's measure from the per-channel bounds on ρ_c, the
    /// per-channel colour agreements and the candidate's combined ρ(h', h').
    fn finish(&self, per_channel: &[f64], histogram: &[f64], own: f64) -> f64 {
        let combine = self.similarity.combine;
        let rho = combine_channels(combine, per_channel.iter().copied()) * (1.0 + SLACK);
        let normalized = || {
            let norm = (combine_channels(combine, self.self_rho.iter().copied()) * own).sqrt();
            if norm > 0.0 {
                rho / norm
            } else {
                0.0
            }
        };
        match self.similarity.measure {
            Measure::Raw => rho,
            Measure::Normalized => normalized(),
            Measure::ColourWeighted => {
                let colour = combine_channels(combine, histogram.iter().map(|v| v.min(1.0)));
                normalized() * (colour * (1.0 + SLACK)).min(1.0).sqrt()
            }
        }
    }
}

/// The screen of `s` (computing its prepared form for the self-similarities).
pub fn screen_of(s: &Spatiogram, params: &ScreenParams) -> Screen {
    Screen::new(s, &Prepared::new(s), params)
}

/// Many screens in one contiguous store (a few flat arrays, not one allocation per
/// entry), so bounding every candidate streams through memory instead of chasing
/// pointers. Entries are appended; a removed entry leaves a hole until
/// [`ScreenSet::compact`].
#[derive(Debug, Clone, Default)]
pub struct ScreenSet {
    schemes: Vec<String>,
    /// Per entry: its scheme (index into `schemes`, `u8::MAX` = removed), its
    /// per-channel self-similarities and its bins' channel ranges.
    scheme_of: Vec<u8>,
    self_rho: Vec<[f32; MAX_SET_CHANNELS]>,
    channels: Vec<u8>,
    bin_ends: Vec<[u32; MAX_SET_CHANNELS]>,
    bin_start: Vec<u32>,
    // bins of every entry, back to back
    bin_index: Vec<u16>,
    bin_cs: Vec<f32>,
    bin_sqrt_n: Vec<f32>,
    bin_sum: Vec<f32>,
    bin_cells_end: Vec<u32>,
    // cells of every bin, back to back
    cell_slab: Vec<u8>,
    cell_value: Vec<f32>,
    removed: usize,
}

/// Channels a [`ScreenSet`] entry may have (every rgY scheme has 3).
pub const MAX_SET_CHANNELS: usize = 4;

/// A slot of a [`ScreenSet`].
pub type Slot = u32;

impl ScreenSet {
    /// Append `screen`; its slot until the next [`ScreenSet::compact`].
    pub fn push(&mut self, screen: &Screen) -> Slot {
        let slot = self.scheme_of.len() as Slot;
        let scheme = match self.schemes.iter().position(|s| *s == screen.scheme) {
            Some(i) => i,
            None => {
                self.schemes.push(screen.scheme.clone());
                self.schemes.len() - 1
            }
        };
        let channels = screen.bin_ends.len().min(MAX_SET_CHANNELS);
        let mut self_rho = [0.0f32; MAX_SET_CHANNELS];
        let mut ends = [0u32; MAX_SET_CHANNELS];
        let bin_base = self.bin_index.len() as u32;
        let cell_base = self.cell_slab.len() as u32;
        for c in 0..channels {
            // the denominator of ρ̂: rounded down, so the bound only grows
            self_rho[c] = round_down(screen.self_rho[c]);
            ends[c] = bin_base + screen.bin_ends[c];
        }
        self.scheme_of.push(scheme.min(254) as u8);
        self.self_rho.push(self_rho);
        self.channels.push(channels as u8);
        self.bin_ends.push(ends);
        self.bin_start.push(bin_base);
        for b in &screen.bins {
            self.bin_index.push(b.index);
            self.bin_cs.push(b.cs);
            self.bin_sqrt_n.push(b.sqrt_n);
            self.bin_sum.push(b.column_sum);
            self.bin_cells_end.push(cell_base + b.cells_end);
        }
        for &(slab, value) in &screen.cells {
            self.cell_slab.push(slab);
            self.cell_value.push(value);
        }
        slot
    }

    /// Forget the entry at `slot` (its space is reclaimed by `compact`).
    pub fn remove(&mut self, slot: Slot) {
        if let Some(s) = self.scheme_of.get_mut(slot as usize) {
            if *s != u8::MAX {
                *s = u8::MAX;
                self.removed += 1;
            }
        }
    }

    pub fn len(&self) -> usize {
        self.scheme_of.len() - self.removed
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Share of the slots that are holes.
    pub fn garbage(&self) -> f64 {
        self.removed as f64 / self.scheme_of.len().max(1) as f64
    }

    /// Rebuild without holes; returns the new slot of every old one (`None`:
    /// removed).
    pub fn compact(&mut self) -> Vec<Option<Slot>> {
        let old = std::mem::take(self);
        let mut map = Vec::with_capacity(old.scheme_of.len());
        for slot in 0..old.scheme_of.len() {
            map.push(old.screen(slot as Slot).map(|s| self.push(&s)));
        }
        map
    }

    /// The screen at `slot`, rebuilt (for persisting and compaction).
    pub fn screen(&self, slot: Slot) -> Option<Screen> {
        let i = slot as usize;
        let scheme = *self.scheme_of.get(i)?;
        if scheme == u8::MAX {
            return None;
        }
        let channels = usize::from(self.channels[i]);
        let first_bin = self.bin_start[i] as usize;
        let last_bin = if channels == 0 {
            first_bin
        } else {
            self.bin_ends[i][channels - 1] as usize
        };
        let first_cell = if first_bin == 0 {
            0
        } else {
            self.bin_cells_end[first_bin - 1] as usize
        };
        let last_cell = if last_bin == 0 {
            0
        } else {
            self.bin_cells_end[last_bin - 1] as usize
        };
        // Entries are stored back to back, so the entry's cells start where the
        // previous bin's end, whatever entry that bin belonged to.
        let first_cell = if last_bin == first_bin {
            last_cell
        } else {
            first_cell
        };
        let bins = (first_bin..last_bin)
            .map(|b| ScreenBin {
                index: self.bin_index[b],
                cs: self.bin_cs[b],
                sqrt_n: self.bin_sqrt_n[b],
                column_sum: self.bin_sum[b],
                cells_end: self.bin_cells_end[b] - first_cell as u32,
            })
            .collect();
        Some(Screen {
            scheme: self.schemes[usize::from(scheme)].clone(),
            bin_ends: self.bin_ends[i][..channels]
                .iter()
                .map(|e| e - first_bin as u32)
                .collect(),
            bins,
            cells: (first_cell..last_cell)
                .map(|c| (self.cell_slab[c], self.cell_value[c]))
                .collect(),
            self_rho: self.self_rho[i][..channels]
                .iter()
                .map(|&v| f64::from(v))
                .collect(),
        })
    }

    pub fn heap_bytes(&self) -> usize {
        self.scheme_of.capacity()
            + self.channels.capacity()
            + self.self_rho.capacity() * std::mem::size_of::<[f32; MAX_SET_CHANNELS]>()
            + self.bin_ends.capacity() * std::mem::size_of::<[u32; MAX_SET_CHANNELS]>()
            + self.bin_start.capacity() * 4
            + self.bin_index.capacity() * 2
            + (self.bin_cs.capacity()
                + self.bin_sqrt_n.capacity()
                + self.bin_sum.capacity()
                + self.bin_cells_end.capacity())
                * 4
            + self.cell_slab.capacity()
            + self.cell_value.capacity() * 4
    }

    /// The bound of `query` against the entry at `slot` (see [`ScreenQuery::bound`]);
    /// `None` for a hole or another scheme.
    pub fn bound(&self, query: &ScreenQuery, slot: Slot) -> Option<f64> {
        let i = slot as usize;
        let scheme = *self.scheme_of.get(i)?;
        if scheme == u8::MAX || self.schemes[usize::from(scheme)] != query.scheme {
            return None;
        }
        let channels = usize::from(self.channels[i]).min(query.cells.len());
        let mut per_channel = [0.0f64; MAX_SET_CHANNELS];
        let mut histogram = [0.0f64; MAX_SET_CHANNELS];
        let mut bin = self.bin_start[i] as usize;
        let mut cell = if bin == 0 {
            0
        } else {
            self.bin_cells_end[bin - 1] as usize
        };
        for (c, total) in per_channel.iter_mut().enumerate().take(channels) {
            let (q, qcs, qsum) = (&query.cells[c], &query.cs[c], &query.sums[c]);
            let end_bin = self.bin_ends[i][c] as usize;
            let mut sum = 0.0f32;
            let mut colour = 0.0f32;
            while bin < end_bin {
                let b = usize::from(self.bin_index[bin]);
                let end = self.bin_cells_end[bin] as usize;
                if let Some(&cs) = qcs.get(b) {
                    colour += query.sqrt_n[c][b] * self.bin_sqrt_n[bin];
                    if cs > 0.0 {
                        let row = &q[b * query.slabs..(b + 1) * query.slabs];
                        let mut dot = 0.0f32;
                        for (&slab, &v) in self.cell_slab[cell..end]
                            .iter()
                            .zip(&self.cell_value[cell..end])
                        {
                            dot += row[usize::from(slab)] * v;
                        }
                        let dropped = DROP_BELOW as f32 * (qsum[b] + self.bin_sum[bin]);
                        sum += (dot + dropped).min(cs * self.bin_cs[bin]);
                    }
                }
                cell = end;
                bin += 1;
            }
            *total = f64::from(sum);
            histogram[c] = f64::from(colour);
        }
        let own = combine_channels(
            query.similarity.combine,
            self.self_rho[i][..channels].iter().map(|&v| f64::from(v)),
        );
        Some(query.finish(&per_channel[..channels], &histogram[..channels], own))
    }
}
