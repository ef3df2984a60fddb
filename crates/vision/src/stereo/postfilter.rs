//! Post-filters on a finished disparity map (`NaN` = invalid).

use rayon::prelude::*;

use super::simd::{multiversion, Isa};

/// 3x3 median of `source` into `target` (borders replicate the edge pixels).
/// Invalid pixels take part as the lowest value, so a pixel becomes invalid when at least five
/// of its nine neighbours are, and a hole surrounded by valid pixels is filled.
pub(super) fn median_3x3(
    isa: Isa,
    source: &[f32],
    target: &mut [f32],
    width: usize,
    height: usize,
) {
    target
        .par_chunks_mut(width)
        .enumerate()
        .for_each(|(y, out)| {
            let row = |dy: usize| {
                let source_y = (y + dy).saturating_sub(1).min(height - 1);
                &source[source_y * width..][..width]
            };
            median_row(isa, [row(0), row(1), row(2)], out);
        });
}

multiversion! {
    fn median_row(rows: [&[f32]; 3], out: &mut [f32]) => median_row_impl
}

#[inline(always)]
fn median_row_impl(rows: [&[f32]; 3], out: &mut [f32]) {
    let width = out.len();
    let rows = rows.map(|row| &row[..width]);
    // Interior pixels (columns x - 1, x, x + 1 with x = i + 1) without clamping, so the loop
    // vectorises across x.
    for (i, value) in out[1..width - 1].iter_mut().enumerate() {
        *value = median_at(rows, [i, i + 1, i + 2]);
    }
    for x in [0, width - 1] {
        out[x] = median_at(rows, [x.saturating_sub(1), x, (x + 1).min(width - 1)]);
    }
}

/// A function rather than a closure: closures are not guaranteed to be inlined into the
/// feature-enabled caller.
#[inline(always)]
fn median_at(rows: [&[f32]; 3], columns: [usize; 3]) -> f32 {
    let mut window = [0.0; 9];
    for (i, cell) in window.iter_mut().enumerate() {
        *cell = lowest_if_invalid(rows[i / 3][columns[i % 3]]);
    }
    invalid_if_lowest(median_of_9(window))
}

#[inline(always)]
fn lowest_if_invalid(value: f32) -> f32 {
    if value.is_nan() {
        f32::NEG_INFINITY
    } else {
        value
    }
}

#[inline(always)]
fn invalid_if_lowest(value: f32) -> f32 {
    if value == f32::NEG_INFINITY {
        f32::NAN
    } else {
        value
    }
}

/// Median of nine NaN-free values (Paeth's 19-exchange network).
#[inline(always)]
fn median_of_9(mut p: [f32; 9]) -> f32 {
    // Spelled out (not a loop over pairs) so the indices are constants and `p` lives in
    // registers; plain compares (no NaN handling needed) map to single min/max instructions.
    #[inline(always)]
    fn exchange(p: &mut [f32; 9], a: usize, b: usize) {
        let (x, y) = (p[a], p[b]);
        p[a] = if x < y { x } else { y };
        p[b] = if x < y { y } else { x };
    }
    exchange(&mut p, 1, 2);
    exchange(&mut p, 4, 5);
    exchange(&mut p, 7, 8);
    exchange(&mut p, 0, 1);
    exchange(&mut p, 3, 4);
    exchange(&mut p, 6, 7);
    exchange(&mut p, 1, 2);
    exchange(&mut p, 4, 5);
    exchange(&mut p, 7, 8);
    exchange(&mut p, 0, 3);
    exchange(&mut p, 5, 8);
    exchange(&mut p, 4, 7);
    exchange(&mut p, 3, 6);
    exchange(&mut p, 1, 4);
    exchange(&mut p, 2, 5);
    exchange(&mut p, 4, 7);
    exchange(&mut p, 4, 2);
    exchange(&mut p, 6, 4);
    exchange(&mut p, 4, 2);
    p[4]
}

/// Scratch of [`remove_speckles`], reused across frames.
#[derive(Debug, Default)]
pub(super) struct SpeckleScratch {
    /// Region label per pixel: 0 for invalid pixels, else `strip start + local label`.
    labels: Vec<u32>,
    /// Union-find forest indexed by label (`parent[0]` unused).
    parent: Vec<u32>,
    /// Pixel count per label, accumulated into the roots, then reused as speckle flag.
    size: Vec<u32>,
    /// Labels used per strip.
    used: Vec<u32>,
}

/// Invalidates every 4-connected region of at most `max_size` pixels, where neighbours belong
/// to one region when their disparities differ by at most `max_step`.
///
/// Union-find labelling: horizontal strips are labelled in parallel by a row-major scan that
/// joins each pixel to its left and upper neighbours; then the strips are joined along their
/// borders and the region sizes are summed. Memory access stays sequential, unlike a flood
/// fill's. The result does not depend on the number of strips.
pub(super) fn remove_speckles(
    disparity: &mut [f32],
    width: usize,
    max_size: usize,
    max_step: f32,
    scratch: &mut SpeckleScratch,
) {
    let SpeckleScratch {
        labels,
        parent,
        size,
        used,
    } = scratch;
    let pixels = disparity.len();
    let height = pixels / width;
    let strip_rows = height.div_ceil(rayon::current_num_threads().clamp(1, height));
    let strip_len = strip_rows * width;
    labels.clear();
    labels.resize(pixels, 0);
    // Labels of a strip starting at pixel `start` are `start + 1 ..= start + strip_len`,
    // so each strip owns the matching stretch of `parent` and `size`.
    parent.resize(pixels + 1, 0);
    size.resize(pixels + 1, 0);
    let close = |a: f32, b: f32| (a - b).abs() <= max_step; // NaN is never close
    disparity
        .par_chunks(strip_len)
        .zip(labels.par_chunks_mut(strip_len))
        .zip(parent[1..].par_chunks_mut(strip_len))
        .zip(size[1..].par_chunks_mut(strip_len))
        .enumerate()
        .map(|(strip, (((disparity, labels), parent), size))| {
            let offset = (strip * strip_len + 1) as u32;
            label_strip(disparity, width, close, labels, parent, size, offset)
        })
        .collect_into_vec(used);

    // Join regions across strip borders, then sum sizes into the roots.
    for border in (strip_len..pixels).step_by(strip_len) {
        for i in border..border + width {
            if close(disparity[i - width], disparity[i]) {
                union(parent, 0, labels[i - width], labels[i]);
            }
        }
    }
    let all_labels = || {
        used.iter()
            .enumerate()
            .flat_map(|(strip, &used)| (1..=used).map(move |l| (strip * strip_len) as u32 + l))
    };
    for label in all_labels() {
        let root = find(parent, 0, label);
        if root != label {
            size[root as usize] += size[label as usize];
        }
    }
    // `size` becomes a speckle flag per label. A root is never larger than its labels, so an
    // ascending pass turns each root into a flag before its labels copy it.
    for label in all_labels() {
        let root = find(parent, 0, label);
        size[label as usize] = if root == label {
            u32::from(size[label as usize] as usize <= max_size)
        } else {
            size[root as usize]
        };
    }
    let is_speckle = &size[..];
    disparity
        .par_chunks_mut(strip_len)
        .zip(labels.par_chunks(strip_len))
        .for_each(|(disparity, labels)| {
            for (value, &label) in disparity.iter_mut().zip(labels) {
                if label > 0 && is_speckle[label as usize] == 1 {
                    *value = f32::NAN;
                }
            }
        });
}

/// Labels one strip; `parent[label - offset]` and `size[label - offset]` belong to `label`.
/// Returns the number of labels used.
fn label_strip(
    disparity: &[f32],
    width: usize,
    close: impl Fn(f32, f32) -> bool,
    labels: &mut [u32],
    parent: &mut [u32],
    size: &mut [u32],
    offset: u32,
) -> u32 {
    let mut used = 0;
    for i in 0..disparity.len() {
        let value = disparity[i];
        if value.is_nan() {
            continue;
        }
        let left = (i % width > 0 && close(disparity[i - 1], value)).then(|| labels[i - 1]);
        let up = (i >= width && close(disparity[i - width], value)).then(|| labels[i - width]);
        let label = match (up, left) {
            // Inside a region both neighbours usually carry the same label already.
            (Some(up), Some(left)) => {
                if up != left {
                    union(parent, offset, up, left);
                }
                up
            }
            (Some(label), None) | (None, Some(label)) => label,
            (None, None) => {
                let label = offset + used;
                parent[used as usize] = label;
                size[used as usize] = 0;
                used += 1;
                label
            }
        };
        labels[i] = label;
        size[(label - offset) as usize] += 1;
    }
    used
}

/// Root of `label`, halving the path on the way; `parent[label - offset]` is its parent.
fn find(parent: &mut [u32], offset: u32, mut label: u32) -> u32 {
    let at = |label: u32| (label - offset) as usize;
    while parent[at(label)] != label {
        let grandparent = parent[at(parent[at(label)])];
        parent[at(label)] = grandparent;
        label = grandparent;
    }
    label
}

/// Merges two regions; the smaller root label becomes the root.
fn union(parent: &mut [u32], offset: u32, a: u32, b: u32) {
    let (a, b) = (find(parent, offset, a), find(parent, offset, b));
    let (low, high) = (a.min(b), a.max(b));
    parent[(high - offset) as usize] = low;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_network_is_a_median() {
        let mut state = 12345u32;
        for _ in 0..500 {
            let mut values = [0.0f32; 9];
            for v in &mut values {
                state = state.wrapping_mul(1664525).wrapping_add(1013904223);
                *v = (state >> 24) as f32;
            }
            let mut sorted = values;
            sorted.sort_by(f32::total_cmp);
            assert_eq!(median_of_9(values), sorted[4]);
        }
    }

    #[test]
    fn median_drops_isolated_pixel_and_fills_isolated_hole() {
        let (w, h) = (5, 5);
        let mut field = vec![f32::NAN; w * h];
        field[2 * w + 2] = 7.0;
        let mut out = vec![0.0; w * h];
        median_3x3(Isa::detect(), &field, &mut out, w, h);
        assert!(out.iter().all(|v| v.is_nan()));

        let mut plane = vec![3.0; w * h];
        plane[2 * w + 2] = f32::NAN;
        median_3x3(Isa::detect(), &plane, &mut out, w, h);
        assert!(out.iter().all(|&v| v == 3.0));
    }

    /// Flood fill per region: the straightforward definition, as the oracle.
    fn speckles_reference(map: &mut [f32], w: usize, max_size: usize, max_step: f32) {
        let mut seen = vec![false; map.len()];
        for seed in 0..map.len() {
            if seen[seed] || map[seed].is_nan() {
                continue;
            }
            seen[seed] = true;
            let mut region = vec![seed];
            let mut next = 0;
            while next < region.len() {
                let p = region[next];
                next += 1;
                let mut neighbours = vec![];
                if p % w > 0 {
                    neighbours.push(p - 1);
                }
                if p % w + 1 < w {
                    neighbours.push(p + 1);
                }
                if p >= w {
                    neighbours.push(p - w);
                }
                if p + w < map.len() {
                    neighbours.push(p + w);
                }
                for q in neighbours {
                    if !seen[q] && (map[q] - map[p]).abs() <= max_step {
                        seen[q] = true;
                        region.push(q);
                    }
                }
            }
            if region.len() <= max_size {
                for p in region {
                    map[p] = f32::NAN;
                }
            }
        }
    }

    #[test]
    fn speckles_match_flood_fill_on_random_maps() {
        let mut state = 99u32;
        let mut scratch = SpeckleScratch::default();
        for (w, h) in [(37, 23), (64, 40), (1, 30), (30, 1)] {
            let map: Vec<f32> = (0..w * h)
                .map(|_| {
                    state = state.wrapping_mul(1664525).wrapping_add(1013904223);
                    match state >> 29 {
                        0 => f32::NAN,
                        level => (level * 3) as f32 + ((state >> 20) & 3) as f32 * 0.4,
                    }
                })
                .collect();
            for (max_size, max_step) in [(3, 1.0), (20, 1.0), (100, 3.5), (0, 1.0)] {
                let mut expected = map.clone();
                speckles_reference(&mut expected, w, max_size, max_step);
                // The thread count sets the number of strips joined along their borders.
                for threads in [1, 3, 7] {
                    let pool = rayon::ThreadPoolBuilder::new()
                        .num_threads(threads)
                        .build()
                        .unwrap();
                    let mut got = map.clone();
                    pool.install(|| remove_speckles(&mut got, w, max_size, max_step, &mut scratch));
                    let bits = |v: &[f32]| v.iter().map(|d| d.to_bits()).collect::<Vec<_>>();
                    assert_eq!(
                        bits(&got),
                        bits(&expected),
                        "{w}x{h} size {max_size} step {max_step} threads {threads}"
                    );
                }
            }
        }
    }

    #[test]
    fn speckles_removed_large_regions_kept() {
        let (w, h) = (10, 6);
        let mut map = vec![5.0; w * h];
        // A 2x2 blob at a different depth, and a gentle ramp that stays one region.
        for (x, y) in [(2, 2), (3, 2), (2, 3), (3, 3)] {
            map[y * w + x] = 20.0;
        }
        for x in 6..10 {
            map[w + x] = 5.0 + 0.5 * (x - 5) as f32;
        }
        let mut scratch = SpeckleScratch::default();
        remove_speckles(&mut map, w, 4, 1.0, &mut scratch);
        for (i, v) in map.iter().enumerate() {
            let (x, y) = (i % w, i / w);
            let in_blob = (2..4).contains(&x) && (2..4).contains(&y);
            assert_eq!(v.is_nan(), in_blob, "pixel ({x}, {y})");
        }
    }
}
