//! Census transform: one bit per window neighbour, set when the neighbour is darker than the
//! centre. Hamming distance between descriptors is the matching cost; it is robust to gain and
//! bias differences between the cameras.

use rayon::prelude::*;

use super::simd::{multiversion, Isa};

/// Census window half sizes; full window is `(2 * half_width + 1) x (2 * half_height + 1)`.
#[derive(Debug, Clone, Copy)]
pub(super) struct CensusWindow {
    pub half_width: usize,
    pub half_height: usize,
}

impl CensusWindow {
    pub(super) fn new((width, height): (u32, u32)) -> Self {
        Self {
            half_width: (width / 2) as usize,
            half_height: (height / 2) as usize,
        }
    }
}

/// Census descriptors of a `width x height` image into `out` (same length), rows in parallel.
/// Neighbours beyond the border are clamped to the nearest edge pixel. Bit `i` of a
/// descriptor compares the `i`-th window pixel (row-major, centre skipped) with the centre.
///
/// `padded` is scratch for the image with replicated borders, which lets every row run the
/// same branch-free loop.
pub(super) fn census_transform(
    isa: Isa,
    image: &[u8],
    width: usize,
    height: usize,
    window: CensusWindow,
    padded: &mut Vec<u8>,
    out: &mut [u64],
) {
    let CensusWindow {
        half_width: hw,
        half_height: hh,
    } = window;
    // At least one full chunk wide, so narrow images need no separate path.
    let padded_width = width.max(CHUNK) + 2 * hw;
    padded.clear();
    for padded_y in 0..height + 2 * hh {
        let row = &image[padded_y.saturating_sub(hh).min(height - 1) * width..][..width];
        padded.extend(std::iter::repeat_n(row[0], hw));
        padded.extend_from_slice(row);
        padded.extend(std::iter::repeat_n(
            row[width - 1],
            padded_width - hw - width,
        ));
    }
    let padded = PaddedImage {
        data: padded,
        width: padded_width,
        window,
    };
    out.par_chunks_mut(width)
        .enumerate()
        .for_each(|(y, row)| census_row(isa, padded, y, row));
}

/// Image with `window.half_width` / `half_height` replicated border pixels on every side.
#[derive(Debug, Clone, Copy)]
struct PaddedImage<'a> {
    data: &'a [u8],
    width: usize,
    window: CensusWindow,
}

/// Pixels per chunk: one 512-bit vector of `u8`.
const CHUNK: usize = 64;

multiversion! {
    fn census_row(image: PaddedImage, y: usize, out: &mut [u64]) => census_row_impl
}

#[inline(always)]
fn census_row_impl(image: PaddedImage, y: usize, out: &mut [u64]) {
    let PaddedImage {
        data,
        width: padded_width,
        window,
    } = image;
    let (window_width, window_height) = (2 * window.half_width + 1, 2 * window.half_height + 1);
    let width = out.len();
    // Chunks of CHUNK pixels; the last one may overlap its predecessor (or, on images
    // narrower than a chunk, cover padding, which is not stored).
    let last = width.saturating_sub(CHUNK);
    for start in (0..last.div_ceil(CHUNK))
        .map(|chunk| chunk * CHUNK)
        .chain([last])
    {
        let row_start = |dy: usize| (y + dy) * padded_width + start;
        let centre = &data[row_start(window.half_height) + window.half_width..][..CHUNK];
        // Bit i of a descriptor is bit i % 8 of byte plane i / 8.
        let mut planes = [[0u8; CHUNK]; 8];
        let mut bit_index = 0;
        for dy in 0..window_height {
            let row = &data[row_start(dy)..][..CHUNK + window_width - 1];
            for dx in 0..window_width {
                if (dx, dy) == (window.half_width, window.half_height) {
                    continue;
                }
                let neighbours = &row[dx..dx + CHUNK];
                let (plane, mask) = (&mut planes[bit_index / 8], 1u8 << (bit_index % 8));
                for ((byte, &n), &c) in plane.iter_mut().zip(neighbours).zip(centre) {
                    *byte |= if n < c { mask } else { 0 };
                }
                bit_index += 1;
            }
        }
        let mut descriptors = [0u64; CHUNK];
        for (plane_index, plane) in planes.iter().enumerate() {
            for (descriptor, &byte) in descriptors.iter_mut().zip(plane) {
                *descriptor |= u64::from(byte) << (8 * plane_index);
            }
        }
        let stored = CHUNK.min(width - start);
        out[start..start + stored].copy_from_slice(&descriptors[..stored]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Straightforward per-pixel definition, used as the oracle.
    fn census_reference(data: &[u8], w: usize, h: usize, window: (u32, u32)) -> Vec<u64> {
        let (hw, hh) = ((window.0 / 2) as isize, (window.1 / 2) as isize);
        let at = |x: isize, y: isize| {
            data[y.clamp(0, h as isize - 1) as usize * w + x.clamp(0, w as isize - 1) as usize]
        };
        let mut out = Vec::with_capacity(w * h);
        for y in 0..h as isize {
            for x in 0..w as isize {
                let mut bits = 0u64;
                let mut bit = 0;
                for dy in -hh..=hh {
                    for dx in -hw..=hw {
                        if dx != 0 || dy != 0 {
                            bits |= u64::from(at(x + dx, y + dy) < at(x, y)) << bit;
                            bit += 1;
                        }
                    }
                }
                out.push(bits);
            }
        }
        out
    }

    fn census(isa: Isa, data: &[u8], w: usize, h: usize, window: (u32, u32)) -> Vec<u64> {
        let mut out = vec![0; w * h];
        let mut padded = Vec::new();
        census_transform(
            isa,
            data,
            w,
            h,
            CensusWindow::new(window),
            &mut padded,
            &mut out,
        );
        out
    }

    #[test]
    fn matches_reference_on_every_level_and_window() {
        // 150 columns: two full chunks plus an overlapping one; 23: narrower than a chunk.
        for (w, h) in [(150, 11), (23, 9)] {
            let data: Vec<u8> = (0..w * h).map(|i| ((i * 7919) % 251) as u8).collect();
            for window in [(3, 3), (5, 5), (7, 5), (9, 7), (3, 21)] {
                let expected = census_reference(&data, w, h, window);
                for isa in [Isa::portable(), Isa::detect()] {
                    let out = census(isa, &data, w, h, window);
                    assert_eq!(out, expected, "{w}x{h}, window {window:?}, {isa:?}");
                }
            }
        }
    }

    #[test]
    fn image_exactly_window_sized() {
        let (w, h) = (9, 7);
        let data: Vec<u8> = (0..w * h).map(|i| (i * 37 % 256) as u8).collect();
        let out = census(Isa::detect(), &data, w, h, (9, 7));
        assert_eq!(out, census_reference(&data, w, h, (9, 7)));
    }
}
