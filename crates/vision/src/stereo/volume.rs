//! Storage for the partial sums that one sweep leaves for the other (see `aggregate.rs`).
//!
//! This volume (`height * width * disparities`) is the only data that does not fit in cache,
//! and its memory traffic dominated the run time with two threads. It is therefore stored
//! compactly: per pixel the minimum partial sum (`u16`) and, per disparity, the excess over
//! it in one byte. The code is exact up to `EXACT` and coarser above, where only candidates
//! far from the best lie (within a sweep, 4 paths differ by at most `4 * (64 + P2)`).

use super::simd::{chunk_starts, min_of, multiversion, scalar_tail, LANES};

/// Excesses below this are stored exactly.
const EXACT: u16 = 192;
/// Step of the coarse range above `EXACT`.
const COARSE_STEP: u16 = 8;
/// Largest representable excess: `EXACT + 63 * COARSE_STEP = 696`; larger ones saturate.
#[cfg(test)]
const MAX_EXCESS: u16 = EXACT + (u8::MAX as u16 - EXACT) * COARSE_STEP;

/// Byte code of an excess: exact below `EXACT`, rounded down to `COARSE_STEP` above.
#[inline(always)]
fn encode(excess: u16) -> u8 {
    let coarse = EXACT + excess.saturating_sub(EXACT) / COARSE_STEP;
    excess.min(coarse).min(u16::from(u8::MAX)) as u8
}

/// Inverse of [`encode`] (exact below `EXACT`): `max(code, 8 * code - 7 * EXACT)`.
#[inline(always)]
pub(super) fn decode(code: u8) -> u16 {
    let code = u16::from(code);
    code.max((code * COARSE_STEP).saturating_sub((COARSE_STEP - 1) * EXACT))
}

/// Rows of the stored volume: `count` codes and one minimum per pixel.
#[derive(Debug)]
pub(super) struct VolumeRows<'a> {
    pub codes: &'a mut [u8],
    pub minima: &'a mut [u16],
}

/// One stored row, read back by the second sweep.
#[derive(Debug, Clone, Copy)]
pub(super) struct StoredRow<'a> {
    pub codes: &'a [u8],
    pub minima: &'a [u16],
}

impl<'a> StoredRow<'a> {
    #[inline(always)]
    pub(super) fn pixel(self, x: usize, count: usize) -> StoredSums<'a> {
        StoredSums {
            codes: &self.codes[x * count..][..count],
            minimum: self.minima[x],
        }
    }
}

/// One pixel's stored partial sums, to be decoded as `minimum + decode(code)`.
#[derive(Debug, Clone, Copy)]
pub(super) struct StoredSums<'a> {
    pub codes: &'a [u8],
    pub minimum: u16,
}

impl VolumeRows<'_> {
    /// A shorter-lived view of the same rows.
    pub(super) fn reborrow(&mut self) -> VolumeRows<'_> {
        VolumeRows {
            codes: self.codes,
            minima: self.minima,
        }
    }

    /// Splits off the first `rows` rows (`width` pixels of `count` codes each).
    pub(super) fn split_at(self, rows: usize, width: usize, count: usize) -> (Self, Self) {
        let (codes_top, codes_bottom) = self.codes.split_at_mut(rows * width * count);
        let (minima_top, minima_bottom) = self.minima.split_at_mut(rows * width);
        (
            VolumeRows {
                codes: codes_top,
                minima: minima_top,
            },
            VolumeRows {
                codes: codes_bottom,
                minima: minima_bottom,
            },
        )
    }
}

multiversion! {
    /// Encodes one row of partial sums (`count` per pixel) into `codes` and `minima`.
    pub(super) fn store_row(sums: &[u16], count: usize, codes: &mut [u8], minima: &mut [u16])
        => store_row_impl
}

#[inline(always)]
fn store_row_impl(sums: &[u16], count: usize, codes: &mut [u8], minima: &mut [u16]) {
    let tail = scalar_tail(count);
    for ((pixel_sums, pixel_codes), minimum) in sums
        .chunks_exact(count)
        .zip(codes.chunks_exact_mut(count))
        .zip(minima.iter_mut())
    {
        let mut lane_min = [u16::MAX; LANES];
        for base in chunk_starts(count) {
            for (min, &sum) in lane_min.iter_mut().zip(&pixel_sums[base..base + LANES]) {
                *min = (*min).min(sum);
            }
        }
        let mut min = min_of(u16::MAX, &lane_min);
        for &sum in &pixel_sums[tail..] {
            min = min.min(sum);
        }
        *minimum = min;
        // Fixed-size chunks through a local array (see `LANES`).
        for base in chunk_starts(count) {
            let mut chunk = [0u8; LANES];
            for (code, &sum) in chunk.iter_mut().zip(&pixel_sums[base..base + LANES]) {
                *code = encode(sum - min);
            }
            pixel_codes[base..base + LANES].copy_from_slice(&chunk);
        }
        for (code, &sum) in pixel_codes[tail..].iter_mut().zip(&pixel_sums[tail..]) {
            *code = encode(sum - min);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::simd::Isa;
    use super::*;

    #[test]
    fn code_is_exact_low_and_monotone_high() {
        let mut previous = 0;
        for excess in 0..=u16::MAX {
            let decoded = decode(encode(excess));
            if excess < EXACT {
                assert_eq!(decoded, excess);
            } else if excess <= MAX_EXCESS {
                assert!(
                    decoded <= excess && excess - decoded < COARSE_STEP,
                    "{excess}"
                );
            } else {
                assert_eq!(decoded, MAX_EXCESS);
            }
            assert!(decoded >= previous, "monotone at {excess}");
            previous = decoded;
        }
    }

    #[test]
    fn rows_keep_minimum_and_excess() {
        let count = 70; // two chunks and a tail
        let sums: Vec<u16> = (0..3 * count)
            .map(|i| (300 + (i * 37) % 900) as u16)
            .collect();
        let (mut codes, mut minima) = (vec![0; sums.len()], vec![0; 3]);
        for isa in [Isa::portable(), Isa::detect()] {
            store_row(isa, &sums, count, &mut codes, &mut minima);
            for (pixel, pixel_sums) in sums.chunks(count).enumerate() {
                let minimum = *pixel_sums.iter().min().unwrap();
                assert_eq!(minima[pixel], minimum);
                for (d, &sum) in pixel_sums.iter().enumerate() {
                    let restored = minimum + decode(codes[pixel * count + d]);
                    assert_eq!(restored, minimum + decode(encode(sum - minimum)));
                }
            }
        }
    }
}
