//! Parameters of the semi-global matcher: disparity range, penalties, checks, and
//! their validation.

use super::StereoError;

/// Largest supported `p2`. Aggregated costs live in `u16`: one path value is at most
/// `max census cost (64) + p2`, and up to 8 of them are summed, so `8 * (64 + 8000) < 65536`.
pub const MAX_P2: u16 = 8000;

/// Largest supported `num_disparities` (bounds buffer sizes; far beyond any useful range).
pub const MAX_DISPARITIES: u32 = 1 << 12;

/// Tuning knobs of the matcher. `Default` suits 9x7 census costs on Middlebury-like scenes.
#[derive(Debug, Clone, PartialEq)]
pub struct SgmParams {
    /// Smallest disparity searched (may be negative).
    pub min_disparity: i32,
    /// Number of disparities searched: `[min_disparity, min_disparity + num_disparities)`.
    pub num_disparities: u32,
    /// Penalty for a disparity change of one pixel between neighbours on a path.
    pub p1: u16,
    /// Penalty for larger disparity jumps; must be `>= p1` and `<= MAX_P2`. Values up to
    /// `255 - census bits` (193 for 9x7) run faster: path costs then fit in bytes.
    pub p2: u16,
    /// Census window `(width, height)`: both odd, at least 3, at most 64 comparison bits
    /// (`width * height - 1 <= 64`), e.g. 9x7 (62 bits) or 7x5.
    pub census_window: (u32, u32),
    /// Aggregation directions: 4 (horizontal + vertical) or 8 (plus diagonals).
    pub paths: u8,
    /// A pixel is invalid when a disparity more than 1 away from the best has an aggregated
    /// cost within this fraction of the best one. `0` disables; must be in `[0, 1)`.
    pub uniqueness_ratio: f32,
    /// Maximum |left - right| disparity difference (px) of the left-right check; negative disables.
    pub lr_max_diff: f32,
    /// Refine disparities to sub-pixel precision by an equiangular (V) fit through the aggregated
    /// costs at the winner and its two neighbours (see `select.rs` for why not a parabola).
    pub subpixel: bool,
    /// Apply a 3x3 median to the disparity map (invalid pixels count as the lowest value,
    /// so an isolated valid pixel is dropped and an isolated hole is filled).
    pub median_filter: bool,
    /// Regions of at most this many 4-connected pixels are invalidated. `0` disables.
    pub speckle_window: u32,
    /// Neighbours whose disparities differ by at most this many pixels belong to one region.
    pub speckle_range: f32,
    /// `0`: run in the ambient rayon pool; otherwise in a local pool of this many threads.
    pub threads: usize,
}

impl Default for SgmParams {
    fn default() -> Self {
        Self {
            min_disparity: 0,
            num_disparities: 64,
            // Census 9x7 costs are 0..=62. P1 ~ 1/6 and P2 ~ 1x of that range: on Middlebury
            // Motorcycle, lower P2 keeps thin structures (bad-2 4.3 % at P2 = 64 vs 4.8 % at 96
            // and 5.3 % at 200), and P2 + 62 <= 255 keeps path costs in bytes (faster).
            p1: 10,
            p2: 64,
            census_window: (9, 7),
            paths: 8,
            uniqueness_ratio: 0.10,
            lr_max_diff: 1.0,
            subpixel: true,
            median_filter: true,
            speckle_window: 100,
            speckle_range: 2.0,
            threads: 0,
        }
    }
}

impl SgmParams {
    /// Checks every field on its own; checks against an image size happen in `match_pair`.
    pub fn validate(&self) -> Result<(), StereoError> {
        let invalid = |field, reason| Err(StereoError::InvalidParam { field, reason });
        if self.num_disparities == 0 {
            return invalid("num_disparities", "must be at least 1");
        }
        if self.num_disparities > MAX_DISPARITIES {
            return invalid("num_disparities", "must be at most 4096");
        }
        if i64::from(self.min_disparity).abs() > i64::from(i32::MAX / 2) {
            return invalid("min_disparity", "magnitude too large");
        }
        if self.p2 < self.p1 {
            return invalid("p2", "must be >= p1");
        }
        if self.p2 > MAX_P2 {
            return invalid("p2", "must be <= 8000 (aggregated costs are 16-bit)");
        }
        let (window_w, window_h) = self.census_window;
        if window_w < 3 || window_h < 3 || window_w % 2 == 0 || window_h % 2 == 0 {
            return invalid("census_window", "both sides must be odd and >= 3");
        }
        if u64::from(window_w) * u64::from(window_h) - 1 > 64 {
            return invalid("census_window", "at most 64 comparisons (e.g. 9x7)");
        }
        if self.paths != 4 && self.paths != 8 {
            return invalid("paths", "must be 4 or 8");
        }
        if !(0.0..1.0).contains(&self.uniqueness_ratio) {
            return invalid("uniqueness_ratio", "must be in [0, 1)");
        }
        if self.lr_max_diff.is_nan() {
            return invalid("lr_max_diff", "must not be NaN");
        }
        if !(self.speckle_range.is_finite() && self.speckle_range >= 0.0) {
            return invalid("speckle_range", "must be finite and >= 0");
        }
        Ok(())
    }

    /// Number of census comparison bits, which is also the largest matching cost.
    pub(super) fn census_bits(&self) -> u32 {
        self.census_window.0 * self.census_window.1 - 1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bad_field(params: SgmParams) -> &'static str {
        match params.validate() {
            Err(StereoError::InvalidParam { field, .. }) => field,
            other => panic!("expected InvalidParam, got {other:?}"),
        }
    }

    #[test]
    fn default_is_valid() {
        assert_eq!(SgmParams::default().validate(), Ok(()));
    }

    #[test]
    fn each_bad_field_is_named() {
        let base = SgmParams::default;
        let cases = [
            (
                SgmParams {
                    num_disparities: 0,
                    ..base()
                },
                "num_disparities",
            ),
            (
                SgmParams {
                    num_disparities: 5000,
                    ..base()
                },
                "num_disparities",
            ),
            (
                SgmParams {
                    min_disparity: i32::MIN,
                    ..base()
                },
                "min_disparity",
            ),
            (
                SgmParams {
                    p1: 20,
                    p2: 10,
                    ..base()
                },
                "p2",
            ),
            (SgmParams { p2: 9000, ..base() }, "p2"),
            (
                SgmParams {
                    census_window: (8, 7),
                    ..base()
                },
                "census_window",
            ),
            (
                SgmParams {
                    census_window: (1, 7),
                    ..base()
                },
                "census_window",
            ),
            (
                SgmParams {
                    census_window: (11, 7),
                    ..base()
                },
                "census_window",
            ),
            (SgmParams { paths: 6, ..base() }, "paths"),
            (
                SgmParams {
                    uniqueness_ratio: 1.0,
                    ..base()
                },
                "uniqueness_ratio",
            ),
            (
                SgmParams {
                    uniqueness_ratio: -0.1,
                    ..base()
                },
                "uniqueness_ratio",
            ),
            (
                SgmParams {
                    lr_max_diff: f32::NAN,
                    ..base()
                },
                "lr_max_diff",
            ),
            (
                SgmParams {
                    speckle_range: f32::INFINITY,
                    ..base()
                },
                "speckle_range",
            ),
        ];
        for (params, field) in cases {
            assert_eq!(bad_field(params), field);
        }
    }

    #[test]
    fn disabling_values_are_valid() {
        let params = SgmParams {
            uniqueness_ratio: 0.0,
            lr_max_diff: -1.0,
            speckle_window: 0,
            paths: 4,
            census_window: (5, 5),
            min_disparity: -8,
            ..SgmParams::default()
        };
        assert_eq!(params.validate(), Ok(()));
    }
}
