//! The ψ kernel, evaluated for up to [`LANES`] yaws of the first argument at once.
//!
//! Every similarity in the crate comes through here (a single yaw is a batch of
//! one), so there is exactly one implementation of ψ. The lanes are plain
//! fixed-size arrays that LLVM vectorises; the loop body is compiled three times
//! (AVX-512, AVX2, baseline) and chosen at run time. Only IEEE add, mul, div and
//! sqrt are used (no fused multiply-add, and `exp` is our own polynomial), so every
//! path gives bit-identical results.

use std::sync::OnceLock;

use super::sym3::{self, Sym3};

/// Yaws evaluated per batch (one AVX-512 register of f64).
pub const LANES: usize = 8;

/// Below `exp(-46) ≈ 1e-20` a term is under one ulp of any similarity that can
/// matter for ranking; it is set to exactly 0, identically on every path.
pub(crate) const EXP_CUTOFF: f64 = -46.0;

/// One mixture component in kernel form.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PComp {
    pub w: f64,
    pub mu: [f64; 3],
    pub cov: Sym3,
    /// |Σ|^¼
    pub det4: f64,
}

impl PComp {
    pub fn new(w: f64, mu: [f64; 3], cov: Sym3) -> Self {
        Self {
            w,
            mu,
            cov,
            det4: sym3::det(&cov).max(0.0).powf(0.25),
        }
    }
}

/// The yaws of one batch as (cos, sin); unused lanes repeat the last yaw.
#[derive(Debug, Clone, Copy)]
pub(crate) struct YawBatch {
    pub cos: [f64; LANES],
    pub sin: [f64; LANES],
    pub len: usize,
}

impl YawBatch {
    pub fn new(yaws: &[f64]) -> Self {
        assert!(
            !yaws.is_empty() && yaws.len() <= LANES,
            "1..=LANES yaws per batch"
        );
        let mut cos = [0.0; LANES];
        let mut sin = [0.0; LANES];
        for l in 0..LANES {
            let (s, c) = yaws[l.min(yaws.len() - 1)].sin_cos();
            cos[l] = c;
            sin[l] = s;
        }
        Self {
            cos,
            sin,
            len: yaws.len(),
        }
    }
}

/// `exp(x)` for x ≤ 0, lane-wise, relative error ≈ 2e-16: Cody–Waite reduction
/// `x = k ln2 + r`, a degree-12 Taylor polynomial for e^r on |r| ≤ ln2/2, and 2^k
/// built in the exponent bits. Branch-free so it vectorises; values below
/// [`EXP_CUTOFF`] are the caller's to discard.
#[inline(always)]
fn exp_lanes(x: [f64; LANES]) -> [f64; LANES] {
    const LN2_HI: f64 = 6.931_471_803_691_238e-1;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    const INV_LN2: f64 = std::f64::consts::LOG2_E;
    // Adding 1.5·2⁵² rounds to an integer and leaves it in the low mantissa bits.
    const SHIFTER: f64 = 6_755_399_441_055_744.0;
    const TAYLOR: [f64; 13] = [
        1.0 / 479_001_600.0,
        1.0 / 39_916_800.0,
        1.0 / 3_628_800.0,
        1.0 / 362_880.0,
        1.0 / 40_320.0,
        1.0 / 5_040.0,
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        0.5,
        1.0,
        1.0,
    ];
    let mut out = [0.0; LANES];
    for l in 0..LANES {
        let x = x[l].max(-700.0);
        let t = x.mul_add(INV_LN2, SHIFTER);
        let k = t - SHIFTER;
        let r = (-k).mul_add(LN2_LO, (-k).mul_add(LN2_HI, x));
        let mut p = TAYLOR[0];
        for &c in &TAYLOR[1..] {
            p = p.mul_add(r, c);
        }
        // t's mantissa holds 2⁵¹ + k
        let k_int = (t.to_bits() & 0x000F_FFFF_FFFF_FFFF) as i64 - (1i64 << 51);
        out[l] = p * f64::from_bits(((k_int + 1023) as u64) << 52);
    }
    out
}

/// Most translations of the first argument one kernel call evaluates (the origin
/// search's grid of 15 offsets fits).
pub(crate) const MAX_SHIFTS: usize = 16;

/// Horizontal translations `o` (x, z) of the first argument, applied before it is
/// turned, each as `R_l·o` per lane of a batch. Evaluating several at once shares
/// everything ψ needs but the mean difference: the summed covariance, its
/// adjugate and determinant, the prefactor. The zero translation changes nothing
/// (adding 0 is exact), so it gives the untranslated value to the bit.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Shifts {
    x: [[f64; LANES]; MAX_SHIFTS],
    z: [[f64; LANES]; MAX_SHIFTS],
    len: usize,
}

impl Shifts {
    /// The first argument as it stands.
    pub fn none() -> Self {
        Self {
            x: [[0.0; LANES]; MAX_SHIFTS],
            z: [[0.0; LANES]; MAX_SHIFTS],
            len: 1,
        }
    }

    /// `offsets` (1..=[`MAX_SHIFTS`]) turned by every yaw of `batch`.
    pub fn new(batch: &YawBatch, offsets: &[[f64; 2]]) -> Self {
        assert!(
            !offsets.is_empty() && offsets.len() <= MAX_SHIFTS,
            "1..=MAX_SHIFTS offsets per call"
        );
        let mut out = Self::none();
        out.len = offsets.len();
        for (k, o) in offsets.iter().enumerate() {
            for l in 0..LANES {
                let [x, _, z] =
                    sym3::rotate_yaw_vec(&[o[0], 0.0, o[1]], batch.cos[l], batch.sin[l]);
                out.x[k][l] = x;
                out.z[k][l] = z;
            }
        }
        out
    }

    pub fn len(&self) -> usize {
        self.len
    }
}

/// One query component per lane: mean, half covariance and |Σ|^¼.
struct Lanes {
    mu: [[f64; LANES]; 3],
    half_cov: [[f64; LANES]; 6],
    det4: [f64; LANES],
}

impl Lanes {
    /// `q` rotated to every yaw of the batch.
    #[inline(always)]
    fn rotations(q: &PComp, batch: &YawBatch) -> Self {
        let mut out = Self {
            mu: [[0.0; LANES]; 3],
            half_cov: [[0.0; LANES]; 6],
            det4: [q.det4; LANES],
        };
        for l in 0..LANES {
            let (c, s) = (batch.cos[l], batch.sin[l]);
            for (dst, v) in out.mu.iter_mut().zip(sym3::rotate_yaw_vec(&q.mu, c, s)) {
                dst[l] = v;
            }
            for (dst, v) in out.half_cov.iter_mut().zip(sym3::rotate_yaw(&q.cov, c, s)) {
                dst[l] = 0.5 * v;
            }
        }
        out
    }

    /// Up to LANES different components as they stand; spare lanes repeat the first.
    #[inline(always)]
    fn components(q: &[PComp]) -> Self {
        let mut out = Self {
            mu: [[0.0; LANES]; 3],
            half_cov: [[0.0; LANES]; 6],
            det4: [0.0; LANES],
        };
        for l in 0..LANES {
            let c = &q[if l < q.len() { l } else { 0 }];
            for (dst, v) in out.mu.iter_mut().zip(c.mu) {
                dst[l] = v;
            }
            for (dst, v) in out.half_cov.iter_mut().zip(c.cov) {
                dst[l] = 0.5 * v;
            }
            out.det4[l] = c.det4;
        }
        out
    }
}

/// `rows[k][l] = Σ_j α'_j ψ(q_l + shift_k, p'_j)` for the `shifts.len()` shifts.
#[inline(always)]
fn rows(q: &Lanes, shifts: &Shifts, e: &[PComp], rows: &mut [[f64; LANES]; MAX_SHIFTS]) {
    let n = shifts.len;
    for row in &mut rows[..n] {
        *row = [0.0; LANES];
    }
    for ej in e {
        let mut adj = [[0.0; LANES]; 6];
        let mut d = [[0.0; LANES]; 3];
        let mut inv_det = [0.0; LANES];
        let mut prefactor = [0.0; LANES];
        for l in 0..LANES {
            let s: Sym3 = std::array::from_fn(|k| ej.cov[k].mul_add(0.5, q.half_cov[k][l]));
            let (a, det) = sym3::adjugate_det(&s);
            // SPD sums have det > 0; the floor only keeps garbage finite.
            let det = det.max(f64::MIN_POSITIVE);
            for k in 0..6 {
                adj[k][l] = a[k];
            }
            for ((d, q), e) in d.iter_mut().zip(&q.mu).zip(&ej.mu) {
                d[l] = q[l] - e;
            }
            let inv_sqrt_det = 1.0 / det.sqrt();
            inv_det[l] = inv_sqrt_det * inv_sqrt_det;
            prefactor[l] = q.det4[l] * ej.det4 * inv_sqrt_det;
        }
        for (k, row) in rows[..n].iter_mut().enumerate() {
            let mut exponent = [0.0; LANES];
            for l in 0..LANES {
                let a: Sym3 = std::array::from_fn(|i| adj[i][l]);
                let shifted = [d[0][l] + shifts.x[k][l], d[1][l], d[2][l] + shifts.z[k][l]];
                exponent[l] = -0.125 * sym3::quadratic_form(&a, &shifted) * inv_det[l];
            }
            let e = exp_lanes(exponent);
            for l in 0..LANES {
                // |Σ|^¼|Σ'|^¼/|S|^½ ≤ 1 (Minkowski): the clamp only removes round-off.
                let v = (prefactor[l] * e[l]).min(1.0);
                let v = if exponent[l] < EXP_CUTOFF { 0.0 } else { v };
                row[l] = ej.w.mul_add(v, row[l]);
            }
        }
    }
}

/// `acc[k][l] = Σ_i Σ_j α_i α'_j ψ(R_l p_i + shift_k, p'_j)` over the components
/// of one bin (`row` is scratch, kept by the caller so it is not zeroed per bin).
#[inline(always)]
fn bin_body(
    q: &[PComp],
    e: &[PComp],
    batch: &YawBatch,
    shifts: &Shifts,
    acc: &mut [[f64; LANES]; MAX_SHIFTS],
    row: &mut [[f64; LANES]; MAX_SHIFTS],
) {
    for acc in &mut acc[..shifts.len] {
        *acc = [0.0; LANES];
    }
    for qi in q {
        rows(&Lanes::rotations(qi, batch), shifts, e, row);
        for (acc, row) in acc[..shifts.len].iter_mut().zip(row.iter()) {
            for l in 0..LANES {
                acc[l] = qi.w.mul_add(row[l], acc[l]);
            }
        }
    }
}

/// `Σ_i Σ_j α_i α'_j ψ(p_i, p'_j)` at yaw 0, eight query components at a time.
/// Same operations in the same order as lane 0 of [`bin_body`] at yaw 0, so the two
/// agree to the bit (a rotation by cos = 1, sin = 0 is exact).
#[inline(always)]
fn bin_single(q: &[PComp], e: &[PComp]) -> f64 {
    let mut total = 0.0;
    let mut row = [[0.0; LANES]; MAX_SHIFTS];
    for chunk in q.chunks(LANES) {
        rows(&Lanes::components(chunk), &Shifts::none(), e, &mut row);
        for (qi, r) in chunk.iter().zip(row[0]) {
            total = qi.w.mul_add(r, total);
        }
    }
    total
}

/// Rotation-invariant facts about a component, used only by the bounds.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PBoundTerms {
    /// |Σ|^⅙, so that √(|Σ|^⅓ |Σ'|^⅓) is a product.
    pub det6: f64,
    /// |Σ|^⅓
    pub det3: f64,
    /// Largest eigenvalue of Σ (slightly inflated).
    pub lambda_max: f64,
    /// Σ_yy, unchanged by a yaw rotation.
    pub cov_yy: f64,
    /// Height and horizontal distance from the yaw axis of the mean.
    pub height: f64,
    pub radius: f64,
}

#[derive(Debug, Clone, Copy)]
pub(crate) struct PBin {
    pub index: u16,
    pub sqrt_n: f64,
    /// √(n · ψᵐᵐ(m, m)): this bin's factor in the Cauchy–Schwarz bound.
    pub sqrt_n_self: f64,
    pub start: u32,
    pub end: u32,
}

/// A channel in kernel form: sorted occupied bins and their components.
#[derive(Debug, Clone, Default)]
pub(crate) struct PChannel {
    pub bins: Vec<PBin>,
    pub comps: Vec<PComp>,
    pub bounds: Vec<PBoundTerms>,
    /// ρ_c(h, h)
    pub self_rho: f64,
}

impl PChannel {
    pub fn comps_of(&self, bin: &PBin) -> &[PComp] {
        &self.comps[bin.start as usize..bin.end as usize]
    }
}

/// Sum `f` over the bins both channels occupy (bins are sorted by index).
#[inline(always)]
pub(crate) fn merge_join(a: &PChannel, b: &PChannel, mut f: impl FnMut(&PBin, &PBin)) {
    let (mut i, mut j) = (0, 0);
    while i < a.bins.len() && j < b.bins.len() {
        let (ba, bb) = (&a.bins[i], &b.bins[j]);
        match ba.index.cmp(&bb.index) {
            std::cmp::Ordering::Less => i += 1,
            std::cmp::Ordering::Greater => j += 1,
            std::cmp::Ordering::Equal => {
                f(ba, bb);
                i += 1;
                j += 1;
            }
        }
    }
}

/// `out[k·C + c][l] = ρ_c(R_l a + shift_k, b)` for every channel pair (merge-join
/// on bin index; C channels).
#[inline(always)]
fn rho_body(
    a: &[PChannel],
    b: &[PChannel],
    batch: &YawBatch,
    shifts: &Shifts,
    out: &mut [[f64; LANES]],
) {
    let channels = a.len().min(b.len());
    for slot in out.iter_mut() {
        *slot = [0.0; LANES];
    }
    let (mut acc, mut row) = ([[0.0; LANES]; MAX_SHIFTS], [[0.0; LANES]; MAX_SHIFTS]);
    // No closures here: a closure would be compiled without the caller's target features.
    for (c, (ca, cb)) in a.iter().zip(b).enumerate() {
        let (mut i, mut j) = (0, 0);
        while i < ca.bins.len() && j < cb.bins.len() {
            let (x, y) = (&ca.bins[i], &cb.bins[j]);
            if x.index < y.index {
                i += 1;
            } else if x.index > y.index {
                j += 1;
            } else {
                bin_body(
                    ca.comps_of(x),
                    cb.comps_of(y),
                    batch,
                    shifts,
                    &mut acc,
                    &mut row,
                );
                let weight = x.sqrt_n * y.sqrt_n;
                for (k, acc) in acc[..shifts.len].iter().enumerate() {
                    let slot = &mut out[k * channels + c];
                    for l in 0..LANES {
                        slot[l] += weight * acc[l];
                    }
                }
                i += 1;
                j += 1;
            }
        }
    }
}

/// `out[c] = ρ_c(a, b)` at yaw 0.
#[inline(always)]
fn rho_single_body(a: &[PChannel], b: &[PChannel], out: &mut [f64]) {
    for ((ca, cb), slot) in a.iter().zip(b).zip(out.iter_mut()) {
        *slot = 0.0;
        let (mut i, mut j) = (0, 0);
        while i < ca.bins.len() && j < cb.bins.len() {
            let (x, y) = (&ca.bins[i], &cb.bins[j]);
            if x.index < y.index {
                i += 1;
            } else if x.index > y.index {
                j += 1;
            } else {
                let weight = x.sqrt_n * y.sqrt_n;
                *slot += weight * bin_single(ca.comps_of(x), cb.comps_of(y));
                i += 1;
                j += 1;
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn rho_single_avx512(a: &[PChannel], b: &[PChannel], out: &mut [f64]) {
    rho_single_body(a, b, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn rho_single_avx2(a: &[PChannel], b: &[PChannel], out: &mut [f64]) {
    rho_single_body(a, b, out)
}

/// `out[c] = ρ_c(a, b)` as given (yaw 0), on the fastest path.
pub(crate) fn rho_single(a: &[PChannel], b: &[PChannel], out: &mut [f64]) {
    match kernel_path() {
        // SAFETY: the feature was detected on this CPU.
        #[cfg(target_arch = "x86_64")]
        KernelPath::Avx512 => unsafe { rho_single_avx512(a, b, out) },
        #[cfg(target_arch = "x86_64")]
        KernelPath::Avx2 => unsafe { rho_single_avx2(a, b, out) },
        _ => rho_single_body(a, b, out),
    }
}

/// The inputs of one batched kernel call: `a` turned by the batch's yaws and
/// moved by the shifts, against `b`.
pub(crate) struct RhoCall<'a> {
    pub a: &'a [PChannel],
    pub b: &'a [PChannel],
    pub batch: &'a YawBatch,
    pub shifts: &'a Shifts,
}

type RhoFn = fn(&RhoCall, &mut [[f64; LANES]]);

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn rho_avx512(c: &RhoCall, out: &mut [[f64; LANES]]) {
    rho_body(c.a, c.b, c.batch, c.shifts, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn rho_avx2(c: &RhoCall, out: &mut [[f64; LANES]]) {
    rho_body(c.a, c.b, c.batch, c.shifts, out)
}

fn rho_portable(c: &RhoCall, out: &mut [[f64; LANES]]) {
    rho_body(c.a, c.b, c.batch, c.shifts, out)
}

/// Which instruction set the kernel runs on (detected once).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KernelPath {
    Avx512,
    Avx2,
    Portable,
}

pub fn kernel_path() -> KernelPath {
    static PATH: OnceLock<KernelPath> = OnceLock::new();
    *PATH.get_or_init(|| {
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("avx512f") {
                return KernelPath::Avx512;
            }
            if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
                return KernelPath::Avx2;
            }
        }
        KernelPath::Portable
    })
}

/// `out[k·C + c][l] = ρ_c(R_l a + shift_k, b)` (`out` holds `shifts.len()` × C
/// slots), on the fastest path this CPU supports.
#[inline]
pub(crate) fn rho_lanes(call: &RhoCall, out: &mut [[f64; LANES]]) {
    let f: RhoFn = match kernel_path() {
        // SAFETY: the feature was detected on this CPU just above.
        #[cfg(target_arch = "x86_64")]
        KernelPath::Avx512 => |call, out| unsafe { rho_avx512(call, out) },
        #[cfg(target_arch = "x86_64")]
        KernelPath::Avx2 => |call, out| unsafe { rho_avx2(call, out) },
        _ => rho_portable,
    };
    f(call, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn single_avx512(a: &[PComp], b: &[PComp]) -> f64 {
    bin_single(a, b)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn single_avx2(a: &[PComp], b: &[PComp]) -> f64 {
    bin_single(a, b)
}

/// ψ(N(μa, Σa), N(μb, Σb)) for covariances in upper-triangle form.
pub(crate) fn psi(mu_a: &sym3::Vec3, cov_a: &Sym3, mu_b: &sym3::Vec3, cov_b: &Sym3) -> f64 {
    psi_mm(
        &[PComp::new(1.0, *mu_a, *cov_a)],
        &[PComp::new(1.0, *mu_b, *cov_b)],
    )
}

/// ψᵐᵐ of two component lists at yaw 0 (self-similarities, single Gaussians), on
/// the dispatched code (the baseline build would call a software fused
/// multiply-add in its inner loop).
pub(crate) fn psi_mm(a: &[PComp], b: &[PComp]) -> f64 {
    match kernel_path() {
        // SAFETY: the feature was detected on this CPU.
        #[cfg(target_arch = "x86_64")]
        KernelPath::Avx512 => unsafe { single_avx512(a, b) },
        #[cfg(target_arch = "x86_64")]
        KernelPath::Avx2 => unsafe { single_avx2(a, b) },
        _ => bin_single(a, b),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_matches_std_to_a_few_ulps() {
        let mut worst: f64 = 0.0;
        for i in 0..=46_000 {
            let x = -(i as f64) * 1e-3 - 1e-7 * (i % 7) as f64;
            let got = exp_lanes([x; LANES])[0];
            let want = x.exp();
            worst = worst.max(((got - want) / want).abs());
        }
        assert!(worst < 1e-15, "worst relative error {worst:e}");
        assert_eq!(exp_lanes([0.0; LANES])[0], 1.0);
    }

    #[test]
    fn the_single_yaw_path_equals_lane_zero_of_a_batch() {
        let comps: Vec<PComp> = (0..11)
            .map(|i| {
                let f = i as f64;
                PComp::new(
                    1.0 / 11.0,
                    [0.05 * f, 0.2, -0.03 * f],
                    [0.02, 0.001 * f, 0.0, 0.015, 0.0, 0.03 + 0.002 * f],
                )
            })
            .collect();
        let (mut acc, mut row) = ([[0.0; LANES]; MAX_SHIFTS], [[0.0; LANES]; MAX_SHIFTS]);
        bin_body(
            &comps,
            &comps[3..],
            &YawBatch::new(&[0.0]),
            &Shifts::none(),
            &mut acc,
            &mut row,
        );
        assert_eq!(bin_single(&comps, &comps[3..]), acc[0][0]);
        assert_eq!(psi_mm(&comps, &comps[3..]), acc[0][0]);
    }

    #[test]
    fn every_path_gives_the_same_bits() {
        let comps: Vec<PComp> = (0..5)
            .map(|i| {
                let f = i as f64;
                PComp::new(
                    0.2,
                    [0.1 * f, 0.3 - 0.05 * f, -0.2 + 0.07 * f],
                    [0.02 + 0.001 * f, 0.003, -0.001, 0.015, 0.002 * f, 0.03],
                )
            })
            .collect();
        let batch = YawBatch::new(&[0.0, 0.3, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        let shifts = Shifts::new(&batch, &[[0.0, 0.0], [0.1, -0.2]]);
        let reference = {
            let (mut acc, mut row) = ([[0.0; LANES]; MAX_SHIFTS], [[0.0; LANES]; MAX_SHIFTS]);
            bin_body(&comps, &comps[1..], &batch, &shifts, &mut acc, &mut row);
            [acc[0], acc[1]]
        };
        #[cfg(target_arch = "x86_64")]
        {
            let channel = |range: (u32, u32)| PChannel {
                bins: vec![PBin {
                    index: 0,
                    sqrt_n: 1.0,
                    sqrt_n_self: 1.0,
                    start: range.0,
                    end: range.1,
                }],
                comps: comps.clone(),
                bounds: Vec::new(),
                self_rho: 1.0,
            };
            let (a, b) = ([channel((0, 5))], [channel((1, 5))]);
            let mut out = [[0.0; LANES]; 2];
            let call = RhoCall {
                a: &a,
                b: &b,
                batch: &batch,
                shifts: &shifts,
            };
            rho_portable(&call, &mut out);
            assert_eq!(out, reference);
            if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
                unsafe { rho_avx2(&call, &mut out) };
                assert_eq!(out, reference);
            }
            if std::is_x86_feature_detected!("avx512f") {
                unsafe { rho_avx512(&call, &mut out) };
                assert_eq!(out, reference);
            }
        }
    }
}
