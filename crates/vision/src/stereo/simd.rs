//! Runtime instruction-set dispatch.
//!
//! The hot loops are written once as plain `#[inline(always)]` Rust over contiguous slices
//! and compiled several times: for the portable baseline and, on x86-64, inside functions
//! carrying `#[target_feature]` so LLVM auto-vectorises them with AVX2 / AVX-512. All kernels
//! are integer-only, so every level produces bit-identical results.

/// Elements per step of the `u16` / `u32` kernels. They process fixed-size chunks because
/// LLVM's loop vectoriser only enters its vector loop when the trip count reaches
/// `vector width * unroll` (128 `u16` with AVX-512): a 64-disparity loop would stay scalar.
pub(super) const LANES: usize = 32;

/// Start offsets of `LANES`-sized chunks covering `0..len`: the whole chunks, then, when
/// `len` is not a multiple but at least `LANES`, one more ending at `len` that overlaps the
/// last. Every kernel run over them writes by assignment and reduces by `min` (ties broken by
/// index), so an element seen twice comes out the same, and a range of e.g. 121 disparities
/// costs no scalar tail (which made it slower than 128). `StepBy` costs more per iteration
/// than the short loops it would drive.
#[inline(always)]
pub(super) fn chunk_starts(len: usize) -> impl Iterator<Item = usize> {
    let overlap = (len >= LANES && !len.is_multiple_of(LANES)).then(|| len - LANES);
    (0..len / LANES).map(|chunk| chunk * LANES).chain(overlap)
}

/// Where the scalar remainder after [`chunk_starts`] begins: nothing is left once `len`
/// holds a whole chunk.
#[inline(always)]
pub(super) fn scalar_tail(len: usize) -> usize {
    if len >= LANES {
        len
    } else {
        0
    }
}

/// Smallest of `init` and `lanes`. A plain indexed loop: the iterator adaptors (`min`,
/// `reduce`) can end up out of line, compiled for the baseline ISA.
#[inline(always)]
pub(super) fn min_of<T: Copy + Ord, const N: usize>(init: T, lanes: &[T; N]) -> T {
    let mut min = init;
    for &lane in lanes {
        min = min.min(lane);
    }
    min
}

/// Instruction-set level used by a matcher. Only [`Isa::detect`] and [`Isa::portable`] create
/// values, which is what makes the `unsafe` calls in [`multiversion!`] sound.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Isa(Level);

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Level {
    Portable,
    #[cfg(target_arch = "x86_64")]
    Avx2,
    #[cfg(target_arch = "x86_64")]
    Avx512,
}

impl Isa {
    /// The best level the running CPU supports.
    pub(super) fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f")
                && std::arch::is_x86_feature_detected!("avx512bw")
                && std::arch::is_x86_feature_detected!("avx512vl")
                && std::arch::is_x86_feature_detected!("avx512vpopcntdq")
                && std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("popcnt")
            {
                return Self(Level::Avx512);
            }
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("popcnt")
            {
                return Self(Level::Avx2);
            }
        }
        Self::portable()
    }

    /// The baseline level of the compilation target (always safe).
    pub(super) fn portable() -> Self {
        Self(Level::Portable)
    }

    pub(super) fn level(self) -> Level {
        self.0
    }
}

/// Defines `fn $name(isa: Isa, args..)` that runs `$body(args..)` compiled for `isa`.
/// Only usable from sibling modules of `simd` (paths are `super::simd::..`).
/// `$body` and everything it calls in its hot loops must be `#[inline(always)]` so that the
/// code is instantiated inside the feature-enabled wrapper.
macro_rules! multiversion {
    ($(#[$meta:meta])* $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) => $body:path) => {
        $(#[$meta])*
        $vis fn $name(isa: super::simd::Isa, $($arg: $ty),*) {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2,popcnt")]
                fn avx2($($arg: $ty),*) {
                    $body($($arg),*)
                }
                #[target_feature(enable = "avx512f,avx512bw,avx512vl,avx512vpopcntdq,avx2,popcnt")]
                fn avx512($($arg: $ty),*) {
                    $body($($arg),*)
                }
                match isa.level() {
                    // SAFETY: `Isa` values of these levels are only created by `Isa::detect`
                    // after `is_x86_feature_detected!` confirmed every enabled feature.
                    super::simd::Level::Avx512 => return unsafe { avx512($($arg),*) },
                    // SAFETY: as above.
                    super::simd::Level::Avx2 => return unsafe { avx2($($arg),*) },
                    super::simd::Level::Portable => {}
                }
            }
            #[cfg(not(target_arch = "x86_64"))]
            let _ = isa;
            $body($($arg),*)
        }
    };
}
pub(super) use multiversion;
