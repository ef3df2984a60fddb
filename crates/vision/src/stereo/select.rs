//! Disparity selection for one row of aggregated costs: winner-takes-all, uniqueness check,
//! sub-pixel refinement and left-right consistency.

use super::cost::SearchRange;
use super::simd::{chunk_starts, min_of, multiversion, scalar_tail, LANES};

/// Per-pixel acceptance rules (copied from `SgmParams`).
#[derive(Debug, Clone, Copy)]
pub(super) struct SelectionRules {
    pub uniqueness_ratio: f32,
    pub lr_max_diff: f32,
    pub subpixel: bool,
}

/// Per-thread buffers reused across rows.
#[derive(Debug, Default)]
pub(super) struct SelectScratch {
    /// Best `(cost << 16) | k` seen per right pixel, indexed `width - 1 - x + k` so that the
    /// candidates of one left pixel are contiguous (right pixel `x - min_disparity - k`).
    right_best: Vec<u32>,
    /// Winning disparity index per left pixel.
    left_best: Vec<u16>,
}

impl SelectScratch {
    pub(super) fn resize(&mut self, range: SearchRange) {
        self.right_best
            .resize(range.width + range.count - 1, u32::MAX);
        self.left_best.resize(range.width, 0);
    }
}

/// Packs a cost and its disparity index so that one integer `min` yields the lowest cost and,
/// on ties, the lowest index (both sides then break ties identically).
#[inline(always)]
fn pack(cost: u16, k: usize) -> u32 {
    (u32::from(cost) << 16) | k as u32
}

#[inline(always)]
fn unpack_index(packed: u32) -> usize {
    (packed & 0xffff) as usize
}

multiversion! {
    /// Writes the left disparity of each pixel of one row to `out` (`NaN` when rejected).
    /// `sums` holds the aggregated costs of the row, `range.count` per pixel.
    pub(super) fn select_row(
        range: SearchRange,
        rules: SelectionRules,
        sums: &[u16],
        scratch: &mut SelectScratch,
        out: &mut [f32],
    ) => select_row_impl
}

#[inline(always)]
fn select_row_impl(
    range: SearchRange,
    rules: SelectionRules,
    sums: &[u16],
    scratch: &mut SelectScratch,
    out: &mut [f32],
) {
    let SearchRange { width, count, .. } = range;
    let right_best = &mut scratch.right_best[..width + count - 1];
    let left_best = &mut scratch.left_best[..width];
    right_best.fill(u32::MAX);

    // Pass 1: winners of the left pixels and, as a by-product, of the right pixels.
    // Neighbouring pixels update overlapping slot windows one slot apart; visiting every
    // 16th pixel in turn makes successive windows 64 bytes apart instead, so each load
    // matches an earlier store exactly and store-to-load forwarding works (a partial overlap
    // stalls the load until the store retires).
    const STRIDE: usize = 16;
    for phase in 0..STRIDE.min(width) {
        for x in (0..(width - phase).div_ceil(STRIDE)).map(|i| phase + i * STRIDE) {
            let right_slots = &mut right_best[width - 1 - x..][..count];
            let pixel_sums = &sums[x * count..][..count];
            left_best[x] = unpack_index(best_candidate(pixel_sums, right_slots)) as u16;
        }
    }

    // Pass 2: accept or reject each winner. The checks are combined without data-dependent
    // branches (which mispredict on real images), so consecutive pixels overlap.
    let pixels = sums
        .chunks_exact(count)
        .zip(out.iter_mut())
        .zip(left_best.iter());
    for (x, ((pixel_sums, disparity), &best_k)) in pixels.enumerate() {
        let best_k = usize::from(best_k);
        let mut valid = range.visible(x).contains(&best_k);
        if rules.uniqueness_ratio > 0.0 {
            valid &= is_unique(pixel_sums, best_k, rules.uniqueness_ratio);
        }
        if rules.lr_max_diff >= 0.0 {
            // Right pixel x - min_disparity - best_k, see `SelectScratch::right_best`.
            let right_k = unpack_index(right_best[width - 1 - x + best_k]);
            valid &= best_k.abs_diff(right_k) as f32 <= rules.lr_max_diff;
        }
        let offset = if rules.subpixel {
            subpixel_offset(pixel_sums, best_k)
        } else {
            0.0
        };
        let value = (range.min_disparity + best_k as isize) as f32 + offset;
        *disparity = if valid { value } else { f32::NAN };
    }
}

/// Lowest packed `(cost, k)` of one pixel; also lowers each right pixel's best in
/// `right_slots` (the slots of this pixel's candidates, in `k` order).
#[inline(always)]
fn best_candidate(sums: &[u16], right_slots: &mut [u32]) -> u32 {
    let mut lane_best = [u32::MAX; LANES];
    // Fixed-size chunks: see `LANES`.
    for base in chunk_starts(sums.len()) {
        let mut packed = [0; LANES];
        for (i, (value, &cost)) in packed.iter_mut().zip(&sums[base..base + LANES]).enumerate() {
            *value = pack(cost, base + i);
        }
        let slots = &mut right_slots[base..base + LANES];
        for ((slot, best), &value) in slots.iter_mut().zip(&mut lane_best).zip(&packed) {
            *slot = (*slot).min(value);
            *best = (*best).min(value);
        }
    }
    let mut best = min_of(u32::MAX, &lane_best);
    for k in scalar_tail(sums.len())..sums.len() {
        let value = pack(sums[k], k);
        right_slots[k] = right_slots[k].min(value);
        best = best.min(value);
    }
    best
}

/// False when a disparity at least 2 away from `best_k` costs within `ratio` of it.
#[inline(always)]
fn is_unique(sums: &[u16], best_k: usize, ratio: f32) -> bool {
    let mut lane_min = [u16::MAX; LANES];
    // `u16` indices keep the mask computation at the width of the costs.
    let best = best_k as u16;
    let rival = |k: usize, cost: u16| {
        if (k as u16).abs_diff(best) > 1 {
            cost
        } else {
            u16::MAX
        }
    };
    for base in chunk_starts(sums.len()) {
        for (i, (min, &cost)) in lane_min
            .iter_mut()
            .zip(&sums[base..base + LANES])
            .enumerate()
        {
            *min = (*min).min(rival(base + i, cost));
        }
    }
    let mut runner_up = min_of(u16::MAX, &lane_min);
    let tail = scalar_tail(sums.len());
    for (i, &cost) in sums[tail..].iter().enumerate() {
        runner_up = runner_up.min(rival(tail + i, cost));
    }
    f32::from(runner_up) * (1.0 - ratio) > f32::from(sums[best_k])
}

/// Sub-pixel offset of the minimum, in `[-0.5, 0.5]`, from the costs at `k - 1`, `k`, `k + 1`
/// by an equiangular (V-shaped) fit: lines of equal and opposite slope through the samples.
/// Census costs grow about linearly with the shift, and SGM's `P1` term flattens the bottom
/// of the curve, so a parabola pulls estimates towards integers (e.g. 10.3 px came out as
/// ~10.07 px on the synthetic test, the V fit gives ~10.13 px).
#[inline(always)]
fn subpixel_offset(sums: &[u16], k: usize) -> f32 {
    // Branch-free: edge winners and flat bottoms yield 0.
    let last = sums.len() - 1;
    let (before, at, after) = (
        i32::from(sums[k.saturating_sub(1)]),
        i32::from(sums[k]),
        i32::from(sums[(k + 1).min(last)]),
    );
    let slope = before.max(after) - at;
    let offset = (before - after) as f32 / (2 * slope.max(1)) as f32;
    if k > 0 && k < last && slope > 0 {
        offset
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const RULES: SelectionRules = SelectionRules {
        uniqueness_ratio: 0.0,
        lr_max_diff: -1.0,
        subpixel: false,
    };

    fn select(range: SearchRange, rules: SelectionRules, sums: &[u16]) -> Vec<f32> {
        let mut scratch = SelectScratch::default();
        scratch.resize(range);
        let mut out = vec![0.0; range.width];
        select_row_impl(range, rules, sums, &mut scratch, &mut out);
        out
    }

    #[test]
    fn v_fit_recovers_vertex() {
        // Samples of 8 * |k - 2.25| + 10 at k = 1, 2, 3.
        let sums = [100, 20, 12, 16, 100];
        let offset = subpixel_offset(&sums, 2);
        assert!((offset - 0.25).abs() < 1e-6, "{offset}");
        let mirrored = [100, 16, 12, 20, 100];
        assert!((subpixel_offset(&mirrored, 2) + 0.25).abs() < 1e-6);
        assert_eq!(subpixel_offset(&sums, 0), 0.0);
        assert_eq!(subpixel_offset(&[5, 5, 5], 1), 0.0);
    }

    #[test]
    fn uniqueness_rejects_close_runner_up() {
        // Neighbours of the best do not count as rivals.
        assert!(is_unique(&[50, 11, 10, 11, 50], 2, 0.1));
        assert!(!is_unique(&[11, 50, 10, 50, 50], 2, 0.1));
        assert!(is_unique(&[12, 50, 10, 50, 50], 2, 0.1));
        // Exact ties are ambiguous even with the smallest ratio.
        assert!(!is_unique(&[10, 50, 10, 50, 50], 2, 1e-6));
    }

    #[test]
    fn left_right_check_uses_right_winner() {
        // Two left pixels compete for right pixel 0; pixel 1 (k = 1) wins it, pixel 0 (k = 0)
        // keeps right pixel 0 only if it is the right pixel's best.
        let range = SearchRange {
            width: 2,
            count: 2,
            min_disparity: 0,
        };
        let rules = SelectionRules {
            lr_max_diff: 0.0,
            ..RULES
        };
        // x = 0: k = 0 costs 20 (k = 1 is out of view); x = 1: k = 1 -> right 0 costs 5.
        let sums = [20, 60, 30, 5];
        let out = select(range, rules, &sums);
        assert!(out[0].is_nan(), "right pixel 0 prefers left pixel 1");
        assert_eq!(out[1], 1.0);
        // Without the check pixel 0 keeps its winner.
        assert_eq!(select(range, RULES, &sums)[0], 0.0);
    }

    #[test]
    fn out_of_view_winner_is_invalid_and_offset_applies() {
        let range = SearchRange {
            width: 3,
            count: 3,
            min_disparity: 1,
        };
        // x = 0 can see no right pixel (x - 1 - k < 0); x = 2 sees k = 0 and 1.
        let sums = [1, 2, 3, 1, 2, 3, 9, 1, 9];
        let out = select(range, RULES, &sums);
        assert!(out[0].is_nan());
        assert_eq!(out[1], 1.0);
        assert_eq!(out[2], 2.0);
    }

    #[test]
    fn chunked_scans_match_a_plain_scan_at_every_count() {
        // Counts below, at and between multiples of LANES: whole chunks, the overlapping
        // last chunk and the scalar remainder all agree with one plain loop.
        for count in 1..=3 * LANES + 5 {
            let sums: Vec<u16> = (0..count).map(|k| ((k * 37 + 11) % 97) as u16).collect();
            let mut slots = vec![u32::MAX; count];
            let best = best_candidate(&sums, &mut slots);
            let plain = (0..count).map(|k| pack(sums[k], k)).min().unwrap();
            assert_eq!(best, plain, "count {count}");
            let expected_slots: Vec<u32> = (0..count).map(|k| pack(sums[k], k)).collect();
            assert_eq!(slots, expected_slots, "count {count}");
            let best_k = unpack_index(best);
            let runner_up = (0..count)
                .filter(|&k| k.abs_diff(best_k) > 1)
                .map(|k| sums[k])
                .min()
                .unwrap_or(u16::MAX);
            for ratio in [0.0, 0.1, 0.5] {
                let expected = f32::from(runner_up) * (1.0 - ratio) > f32::from(sums[best_k]);
                assert_eq!(is_unique(&sums, best_k, ratio), expected, "count {count}");
            }
        }
    }
}
