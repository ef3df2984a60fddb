//! Per-row matching cost: Hamming distance between left and right census descriptors.

use super::simd::{chunk_starts, multiversion, scalar_tail, LANES};

/// Geometry of the disparity search shared by the cost, aggregation and selection stages.
#[derive(Debug, Clone, Copy)]
pub(super) struct SearchRange {
    pub width: usize,
    /// Number of disparities, the length of every per-pixel cost vector.
    pub count: usize,
    pub min_disparity: isize,
}

impl SearchRange {
    /// Disparity indices `k` whose right pixel `x - min_disparity - k` lies inside the image.
    #[inline(always)]
    pub(super) fn visible(&self, x: usize) -> std::ops::Range<usize> {
        let shifted = x as isize - self.min_disparity; // k for right pixel 0
        let first = (shifted - (self.width as isize - 1)).clamp(0, self.count as isize) as usize;
        let end = (shifted + 1).clamp(0, self.count as isize) as usize;
        first..end.max(first)
    }
}

multiversion! {
    /// Fills `costs[x * count + k]` with the cost of matching left pixel `x` with right pixel
    /// `x - min_disparity - k`; right pixels outside the image cost `out_of_view`.
    ///
    /// `right_reversed` is the right census row in reverse order, so that for a fixed `x` the
    /// candidates are contiguous and ascending in `k` and the popcount loop vectorises.
    pub(super) fn cost_row(
        range: SearchRange,
        left: &[u64],
        right_reversed: &[u64],
        out_of_view: u8,
        costs: &mut [u8],
    ) => cost_row_impl
}

#[inline(always)]
fn cost_row_impl(
    range: SearchRange,
    left: &[u64],
    right_reversed: &[u64],
    out_of_view: u8,
    costs: &mut [u8],
) {
    let SearchRange {
        width,
        count,
        min_disparity,
    } = range;
    for (x, (&descriptor, pixel_costs)) in left[..width]
        .iter()
        .zip(costs.chunks_exact_mut(count))
        .enumerate()
    {
        let visible = range.visible(x);
        // Only the first and last columns see part of the range (a `fill` call per
        // pixel would cost more than the popcounts of narrow ranges).
        if visible.len() < count {
            pixel_costs[..visible.start].fill(out_of_view);
            pixel_costs[visible.end..].fill(out_of_view);
            if visible.is_empty() {
                continue;
            }
        }
        // Reversed index of right pixel x - min_disparity - k is width - 1 - x + min_disparity + k
        // (non-negative for visible k).
        let first = width as isize - 1 - x as isize + min_disparity + visible.start as isize;
        let first = first as usize;
        let candidates = &right_reversed[first..first + visible.len()];
        let visible_costs = &mut pixel_costs[visible];
        // Fixed-size chunks: see `LANES`.
        for base in chunk_starts(candidates.len()) {
            let mut chunk = [0u8; LANES];
            for (cost, &right) in chunk.iter_mut().zip(&candidates[base..base + LANES]) {
                *cost = hamming(descriptor, right);
            }
            visible_costs[base..base + LANES].copy_from_slice(&chunk);
        }
        let tail = scalar_tail(candidates.len());
        for (cost, &right) in visible_costs[tail..].iter_mut().zip(&candidates[tail..]) {
            *cost = hamming(descriptor, right);
        }
    }
}

#[inline(always)]
fn hamming(a: u64, b: u64) -> u8 {
    (a ^ b).count_ones() as u8
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn costs_follow_the_disparity_convention() {
        let width = 6;
        let left: Vec<u64> = (0..width as u64).map(|i| 1 << i).collect();
        let right: Vec<u64> = (0..width as u64).map(|i| 3 << i).collect();
        let right_reversed: Vec<u64> = right.iter().rev().copied().collect();
        for min_disparity in [-2isize, 0, 1] {
            let range = SearchRange {
                width,
                count: 4,
                min_disparity,
            };
            let mut costs = vec![0u8; width * 4];
            cost_row_impl(range, &left, &right_reversed, 99, &mut costs);
            for x in 0..width {
                for k in 0..4 {
                    let xr = x as isize - min_disparity - k as isize;
                    let expected = if (0..width as isize).contains(&xr) {
                        (left[x] ^ right[xr as usize]).count_ones() as u8
                    } else {
                        99
                    };
                    assert_eq!(
                        costs[x * 4 + k],
                        expected,
                        "x {x} k {k} min {min_disparity}"
                    );
                }
            }
        }
    }
}
