//! The ψ kernel, evaluated for up to [`LANES`] yaws of the first argument at once.
//!
//! Every similarity in the crate comes through here (a single yaw is a batch of
//! one), so there is exactly one implementation of ψ. The lanes are plain
//! fixed-size arrays that LLVM vectorises; the loop body is compiled three times
//! (AVX-512, AVX2, baseline) and chosen at run time. Only IEEE add, mul, div, sqrt
//! and fused multiply-add (exactly rounded in hardware and in libm alike) are used,
//! and `exp` is our own polynomial, so every path gives bit-identical results. The
//! terms are f64 for every similarity a caller sees, f32 ([`Real`]) for the coarse
//! stages of the screened search, which only rank.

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

/// `exp(x)` for x ≤ 0, lane-wise, relative error ≈ 2e-16 in f64 and 1e-7 in f32:
/// Cody–Waite reduction `x = k ln2 + r`, a Taylor polynomial for e^r on
/// |r| ≤ ln2/2 (degree 12 in f64, 7 in f32), and 2^k built in the exponent bits.
/// Branch-free so it vectorises; values below [`EXP_CUTOFF`] are the caller's to
/// discard.
#[inline(always)]
fn exp_lanes<T: Real>(x: [T; LANES]) -> [T; LANES] {
    let mut out = [T::ZERO; LANES];
    for l in 0..LANES {
        let x = x[l].max(T::EXP_FLOOR);
        let t = x.mul_add(T::INV_LN2, T::SHIFTER);
        let k = t - T::SHIFTER;
        let r = (-k).mul_add(T::LN2_LO, (-k).mul_add(T::LN2_HI, x));
        let mut p = T::TAYLOR[0];
        for &c in &T::TAYLOR[1..] {
            p = p.mul_add(r, c);
        }
        out[l] = p * T::two_to_shifted(t);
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

/// [`Shifts`] in the lanes' float type.
struct LaneShifts<T> {
    x: [[T; LANES]; MAX_SHIFTS],
    z: [[T; LANES]; MAX_SHIFTS],
    len: usize,
}

impl<T: Real> LaneShifts<T> {
    #[inline(always)]
    fn of(s: &Shifts) -> Self {
        let mut out = Self {
            x: [[T::ZERO; LANES]; MAX_SHIFTS],
            z: [[T::ZERO; LANES]; MAX_SHIFTS],
            len: s.len,
        };
        for k in 0..s.len {
            out.x[k] = s.x[k].map(T::of);
            out.z[k] = s.z[k].map(T::of);
        }
        out
    }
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

/// The float type of the kernel's lanes: f64 for every similarity a caller sees,
/// f32 (half the bytes, so twice the lanes per vector register) for the coarse
/// stages of the screened search, which only rank candidates.
pub(crate) trait Real:
    'static
    + Copy
    + PartialOrd
    + std::ops::Add<Output = Self>
    + std::ops::Sub<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::Div<Output = Self>
    + std::ops::Neg<Output = Self>
{
    const ZERO: Self;
    /// [`exp_lanes`]' constants: ln 2 split in two, 1/ln 2, the shifter that
    /// rounds to an integer left in the low mantissa bits, the Taylor
    /// coefficients from the highest degree, and a floor that keeps 2^k normal.
    const LN2_HI: Self;
    const LN2_LO: Self;
    const INV_LN2: Self;
    const SHIFTER: Self;
    const TAYLOR: &'static [Self];
    const EXP_FLOOR: Self;
    /// 2^k for `t = k + SHIFTER` (k in the low mantissa bits).
    fn two_to_shifted(t: Self) -> Self;
    fn of(v: f64) -> Self;
    fn to_f64(self) -> f64;
    fn mul_add(self, a: Self, b: Self) -> Self;
    fn sqrt(self) -> Self;
    fn min(self, other: Self) -> Self;
    fn max(self, other: Self) -> Self;
    fn min_positive() -> Self;
}

/// The methods both float types implement alike.
macro_rules! real_arithmetic {
    ($t:ty) => {
        #[inline(always)]
        fn of(v: f64) -> Self {
            v as $t
        }
        #[inline(always)]
        fn to_f64(self) -> f64 {
            f64::from(self)
        }
        #[inline(always)]
        fn mul_add(self, a: Self, b: Self) -> Self {
            <$t>::mul_add(self, a, b)
        }
        #[inline(always)]
        fn sqrt(self) -> Self {
            <$t>::sqrt(self)
        }
        #[inline(always)]
        fn min(self, other: Self) -> Self {
            <$t>::min(self, other)
        }
        #[inline(always)]
        fn max(self, other: Self) -> Self {
            <$t>::max(self, other)
        }
        #[inline(always)]
        fn min_positive() -> Self {
            <$t>::MIN_POSITIVE
        }
    };
}

impl Real for f64 {
    const ZERO: Self = 0.0;
    const LN2_HI: Self = 6.931_471_803_691_238e-1;
    const LN2_LO: Self = 1.908_214_929_270_587_7e-10;
    const INV_LN2: Self = std::f64::consts::LOG2_E;
    // 1.5·2⁵²
    const SHIFTER: Self = 6_755_399_441_055_744.0;
    const TAYLOR: &'static [Self] = &[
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
    const EXP_FLOOR: Self = -700.0;
    #[inline(always)]
    fn two_to_shifted(t: Self) -> Self {
        // t's mantissa holds 2⁵¹ + k
        let k = (t.to_bits() & 0x000F_FFFF_FFFF_FFFF) as i64 - (1i64 << 51);
        f64::from_bits(((k + 1023) as u64) << 52)
    }
    real_arithmetic!(f64);
}

impl Real for f32 {
    const ZERO: Self = 0.0;
    const LN2_HI: Self = 0.693_359_4;
    const LN2_LO: Self = -2.121_944_4e-4;
    const INV_LN2: Self = std::f32::consts::LOG2_E;
    // 1.5·2²³
    const SHIFTER: Self = 12_582_912.0;
    const TAYLOR: &'static [Self] = &[
        1.0 / 5_040.0,
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        0.5,
        1.0,
        1.0,
    ];
    // Below −80 the result is discarded (EXP_CUTOFF); this keeps 2^k normal.
    const EXP_FLOOR: Self = -80.0;
    #[inline(always)]
    fn two_to_shifted(t: Self) -> Self {
        // t's mantissa holds 2²² + k
        let k = (t.to_bits() & 0x007F_FFFF) as i32 - (1i32 << 22);
        f32::from_bits(((k + 127) as u32) << 23)
    }
    real_arithmetic!(f32);
}

/// One query component per lane: mean, half covariance and |Σ|^¼.
struct Lanes<T> {
    mu: [[T; LANES]; 3],
    half_cov: [[T; LANES]; 6],
    det4: [T; LANES],
}

impl<T: Real> Lanes<T> {
    /// `q` rotated to every yaw of the batch (in f64, then in the lanes' type).
    #[inline(always)]
    fn rotations(q: &PComp, batch: &YawBatch) -> Self {
        let mut out = Self {
            mu: [[T::ZERO; LANES]; 3],
            half_cov: [[T::ZERO; LANES]; 6],
            det4: [T::of(q.det4); LANES],
        };
        for l in 0..LANES {
            let (c, s) = (batch.cos[l], batch.sin[l]);
            for (dst, v) in out.mu.iter_mut().zip(sym3::rotate_yaw_vec(&q.mu, c, s)) {
                dst[l] = T::of(v);
            }
            for (dst, v) in out.half_cov.iter_mut().zip(sym3::rotate_yaw(&q.cov, c, s)) {
                dst[l] = T::of(0.5 * v);
            }
        }
        out
    }

    /// Up to LANES different components as they stand; spare lanes repeat the first.
    #[inline(always)]
    fn components(q: &[PComp]) -> Self {
        let mut out = Self {
            mu: [[T::ZERO; LANES]; 3],
            half_cov: [[T::ZERO; LANES]; 6],
            det4: [T::ZERO; LANES],
        };
        for l in 0..LANES {
            let c = &q[if l < q.len() { l } else { 0 }];
            for (dst, v) in out.mu.iter_mut().zip(c.mu) {
                dst[l] = T::of(v);
            }
            for (dst, v) in out.half_cov.iter_mut().zip(c.cov) {
                dst[l] = T::of(0.5 * v);
            }
            out.det4[l] = T::of(c.det4);
        }
        out
    }
}

/// `rows[k][l] = Σ_j α'_j ψ(q_l + shift_k, p'_j)` for the `shifts.len()` shifts.
#[inline(always)]
fn rows<T: Real>(
    q: &Lanes<T>,
    shifts: &LaneShifts<T>,
    e: &[PComp],
    rows: &mut [[T; LANES]; MAX_SHIFTS],
) {
    let n = shifts.len;
    for row in &mut rows[..n] {
        *row = [T::ZERO; LANES];
    }
    let (half, one) = (T::of(0.5), T::of(1.0));
    let (eighth, cutoff) = (T::of(-0.125), T::of(EXP_CUTOFF));
    for ej in e {
        let (cov, mu) = (ej.cov.map(T::of), ej.mu.map(T::of));
        let (w, det4) = (T::of(ej.w), T::of(ej.det4));
        let mut adj = [[T::ZERO; LANES]; 6];
        let mut d = [[T::ZERO; LANES]; 3];
        let mut inv_det = [T::ZERO; LANES];
        let mut prefactor = [T::ZERO; LANES];
        for l in 0..LANES {
            let s: [T; 6] = std::array::from_fn(|k| cov[k].mul_add(half, q.half_cov[k][l]));
            let (a, det) = sym3::adjugate_det(&s);
            // SPD sums have det > 0; the floor only keeps garbage finite.
            let det = det.max(T::min_positive());
            for k in 0..6 {
                adj[k][l] = a[k];
            }
            for ((d, q), &e) in d.iter_mut().zip(&q.mu).zip(&mu) {
                d[l] = q[l] - e;
            }
            let inv_sqrt_det = one / det.sqrt();
            inv_det[l] = inv_sqrt_det * inv_sqrt_det;
            prefactor[l] = q.det4[l] * det4 * inv_sqrt_det;
        }
        for (k, row) in rows[..n].iter_mut().enumerate() {
            let mut exponent = [T::ZERO; LANES];
            for l in 0..LANES {
                let a: [T; 6] = std::array::from_fn(|i| adj[i][l]);
                let shifted = [d[0][l] + shifts.x[k][l], d[1][l], d[2][l] + shifts.z[k][l]];
                exponent[l] = eighth * sym3::quadratic_form(&a, &shifted) * inv_det[l];
            }
            let e = exp_lanes(exponent);
            for l in 0..LANES {
                // |Σ|^¼|Σ'|^¼/|S|^½ ≤ 1 (Minkowski): the clamp only removes round-off.
                let v = (prefactor[l] * e[l]).min(one);
                let v = if exponent[l] < cutoff { T::ZERO } else { v };
                row[l] = w.mul_add(v, row[l]);
            }
        }
    }
}

/// `acc[k][l] = Σ_i Σ_j α_i α'_j ψ(R_l p_i + shift_k, p'_j)` over the components
/// of one bin (`row` is scratch, kept by the caller so it is not zeroed per bin).
#[inline(always)]
fn bin_body<T: Real>(
    q: &[PComp],
    e: &[PComp],
    batch: &YawBatch,
    shifts: &LaneShifts<T>,
    acc: &mut [[T; LANES]; MAX_SHIFTS],
    row: &mut [[T; LANES]; MAX_SHIFTS],
) {
    for acc in &mut acc[..shifts.len] {
        *acc = [T::ZERO; LANES];
    }
    for qi in q {
        rows(&Lanes::rotations(qi, batch), shifts, e, row);
        let w = T::of(qi.w);
        for (acc, row) in acc[..shifts.len].iter_mut().zip(row.iter()) {
            for l in 0..LANES {
                acc[l] = w.mul_add(row[l], acc[l]);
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
    let shifts = LaneShifts::of(&Shifts::none());
    for chunk in q.chunks(LANES) {
        rows(&Lanes::components(chunk), &shifts, e, &mut row);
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
fn rho_body<T: Real>(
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
    let shifts = &LaneShifts::<T>::of(shifts);
    let mut acc = [[T::ZERO; LANES]; MAX_SHIFTS];
    let mut row = [[T::ZERO; LANES]; MAX_SHIFTS];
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
                        slot[l] += weight * acc[l].to_f64();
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
unsafe fn rho_avx512<T: Real>(c: &RhoCall, out: &mut [[f64; LANES]]) {
    rho_body::<T>(c.a, c.b, c.batch, c.shifts, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn rho_avx2<T: Real>(c: &RhoCall, out: &mut [[f64; LANES]]) {
    rho_body::<T>(c.a, c.b, c.batch, c.shifts, out)
}

fn rho_portable<T: Real>(c: &RhoCall, out: &mut [[f64; LANES]]) {
    rho_body::<T>(c.a, c.b, c.batch, c.shifts, out)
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
/// The sums are f64 either way; `T` is the float type of ψ's terms (f32 for the
/// coarse stages).
#[inline]
pub(crate) fn rho_lanes<T: Real>(call: &RhoCall, out: &mut [[f64; LANES]]) {
    let f: RhoFn = match kernel_path() {
        // SAFETY: the feature was detected on this CPU just above.
        #[cfg(target_arch = "x86_64")]
        KernelPath::Avx512 => |call, out| unsafe { rho_avx512::<T>(call, out) },
        #[cfg(target_arch = "x86_64")]
        KernelPath::Avx2 => |call, out| unsafe { rho_avx2::<T>(call, out) },
        _ => rho_portable::<T>,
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
    fn exp_f32_matches_std_to_single_precision() {
        let mut worst: f64 = 0.0;
        for i in 0..=46_000 {
            let x = -(i as f32) * 1e-3;
            let got = f64::from(exp_lanes::<f32>([x; LANES])[0]);
            let want = f64::from(x).exp();
            worst = worst.max(((got - want) / want).abs());
        }
        assert!(worst < 1e-6, "worst relative error {worst:e}");
        assert_eq!(exp_lanes::<f32>([0.0; LANES])[0], 1.0);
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
            &LaneShifts::of(&Shifts::none()),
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
            let lane_shifts = LaneShifts::of(&shifts);
            bin_body(
                &comps,
                &comps[1..],
                &batch,
                &lane_shifts,
                &mut acc,
                &mut row,
            );
            [acc[0], acc[1]]
        };
        let reference_f32 = {
            let (mut acc, mut row) = ([[0.0f32; LANES]; MAX_SHIFTS], [[0.0f32; LANES]; MAX_SHIFTS]);
            let lane_shifts = LaneShifts::of(&shifts);
            bin_body(
                &comps,
                &comps[1..],
                &batch,
                &lane_shifts,
                &mut acc,
                &mut row,
            );
            [acc[0].map(f64::from), acc[1].map(f64::from)]
        };
        for (full, coarse) in reference
            .iter()
            .flatten()
            .zip(reference_f32.iter().flatten())
        {
            assert!(
                (full - coarse).abs() <= 1e-5 * full.abs().max(1e-3),
                "{coarse} vs {full}"
            );
        }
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
            rho_portable::<f64>(&call, &mut out);
            assert_eq!(out, reference);
            let mut coarse = [[0.0; LANES]; 2];
            rho_portable::<f32>(&call, &mut coarse);
            assert_eq!(coarse, reference_f32);
            if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
                unsafe { rho_avx2::<f64>(&call, &mut out) };
                assert_eq!(out, reference);
                unsafe { rho_avx2::<f32>(&call, &mut coarse) };
                assert_eq!(coarse, reference_f32);
            }
            if std::is_x86_feature_detected!("avx512f") {
                unsafe { rho_avx512::<f64>(&call, &mut out) };
                assert_eq!(out, reference);
                unsafe { rho_avx512::<f32>(&call, &mut coarse) };
                assert_eq!(coarse, reference_f32);
            }
        }
    }
}
