//! Semi-global matching (SGM) for rectified stereo pairs.
//!
//! Pipeline: census transform (window `SgmParams::census_window`) → Hamming matching cost →
//! aggregation along 4 or 8 paths → winner-takes-all with uniqueness check, equiangular
//! sub-pixel refinement and left-right consistency check → optional 3x3 median → speckle
//! removal.
//!
//! Convention: left pixel `(u, v)` with disparity `d` matches right pixel `(u - d, v)`.
//! The module is pure (slices in, values out), never panics on bad input and uses rayon for
//! parallelism: census and post-filter rows run in parallel, and aggregation runs as two
//! concurrent sweeps (see `aggregate.rs`).

mod aggregate;
mod census;
mod cost;
mod error;
mod params;
mod postfilter;
mod select;
mod simd;
mod volume;

pub use error::{ImageSide, StereoError};
pub use params::{SgmParams, MAX_DISPARITIES, MAX_P2};

use aggregate::{narrow_path_costs, Direction, PathCost, Penalties, Sweep, SweepInput};
use census::{census_transform, CensusWindow};
use cost::SearchRange;
use postfilter::{median_3x3, remove_speckles, SpeckleScratch};
use select::SelectionRules;
use simd::Isa;
use volume::VolumeRows;

/// Borrowed 8-bit grayscale image, row-major, `data.len() == width * height`.
#[derive(Debug, Clone, Copy)]
pub struct GrayImage<'a> {
    pub width: usize,
    pub height: usize,
    pub data: &'a [u8],
}

impl<'a> GrayImage<'a> {
    /// Checked constructor; `match_pair` re-checks images built from the public fields.
    pub fn new(width: usize, height: usize, data: &'a [u8]) -> Result<Self, StereoError> {
        let image = Self {
            width,
            height,
            data,
        };
        image.check_len(ImageSide::Input)?;
        Ok(image)
    }

    fn check_len(&self, side: ImageSide) -> Result<(), StereoError> {
        let expected = self.width.checked_mul(self.height);
        if expected == Some(self.data.len()) {
            Ok(())
        } else {
            Err(StereoError::DataLength {
                side,
                expected,
                actual: self.data.len(),
            })
        }
    }
}

/// Converts packed 8-bit RGB to BT.601 luma (`0.299 R + 0.587 G + 0.114 B`, rounded).
pub fn rgb_to_gray(rgb: &[u8], width: usize, height: usize) -> Result<Vec<u8>, StereoError> {
    let expected = width.checked_mul(height).and_then(|n| n.checked_mul(3));
    if expected != Some(rgb.len()) {
        return Err(StereoError::DataLength {
            side: ImageSide::Input,
            expected,
            actual: rgb.len(),
        });
    }
    // Weights scaled by 2^16 (19595 + 38470 + 7471 = 65536).
    Ok(rgb
        .chunks_exact(3)
        .map(|p| {
            let luma = 19595 * u32::from(p[0]) + 38470 * u32::from(p[1]) + 7471 * u32::from(p[2]);
            ((luma + (1 << 15)) >> 16) as u8
        })
        .collect())
}

/// Disparity of each left-image pixel in pixels, row-major; `f32::NAN` marks invalid pixels.
#[derive(Debug, Clone, PartialEq)]
pub struct DisparityMap {
    pub width: usize,
    pub height: usize,
    pub data: Vec<f32>,
}

impl DisparityMap {
    /// Disparity at `(x, y)`, `None` when invalid or outside the map.
    pub fn get(&self, x: usize, y: usize) -> Option<f32> {
        if x >= self.width {
            return None;
        }
        self.data
            .get(y.checked_mul(self.width)?.checked_add(x)?)
            .copied()
            .filter(|d| !d.is_nan())
    }
}

/// Matches one pair with a throw-away [`SgmMatcher`]. For a video stream keep a matcher:
/// it reuses its buffers (about `width * height * (num_disparities + 40)` bytes) and its
/// thread pool.
pub fn match_pair(
    left: &GrayImage,
    right: &GrayImage,
    params: &SgmParams,
) -> Result<DisparityMap, StereoError> {
    SgmMatcher::new(params.clone())?.compute(left, right)
}

/// Reusable matcher: validated parameters, optional local thread pool and frame buffers.
pub struct SgmMatcher {
    params: SgmParams,
    pool: Option<rayon::ThreadPool>,
    isa: Isa,
    workspace: Workspace,
}

impl std::fmt::Debug for SgmMatcher {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SgmMatcher")
            .field("params", &self.params)
            .field("isa", &self.isa)
            .finish_non_exhaustive()
    }
}

/// Buffers sized for the last frame.
#[derive(Debug)]
struct Workspace {
    /// Input images with replicated borders for the census transform.
    padded_left: Vec<u8>,
    padded_right: Vec<u8>,
    census_left: Vec<u64>,
    census_right: Vec<u64>,
    /// Partial sums one sweep leaves for the other (see `volume.rs`):
    /// `height * width * num_disparities` codes and `height * width` minima.
    volume_codes: Vec<u8>,
    volume_minima: Vec<u16>,
    /// Sweeps with `u8` path costs, used when they fit (see `aggregate.rs`), else `u16`.
    narrow: [Sweep<u8>; 2],
    wide: [Sweep<u16>; 2],
    /// Raw disparities before the median filter.
    unfiltered: Vec<f32>,
    speckle: SpeckleScratch,
}

impl SgmMatcher {
    pub fn new(params: SgmParams) -> Result<Self, StereoError> {
        params.validate()?;
        let pool = match params.threads {
            0 => None,
            threads => Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .map_err(|e| StereoError::ThreadPool(e.to_string()))?,
            ),
        };
        Ok(Self {
            params,
            pool,
            isa: Isa::detect(),
            workspace: Workspace {
                padded_left: Vec::new(),
                padded_right: Vec::new(),
                census_left: Vec::new(),
                census_right: Vec::new(),
                volume_codes: Vec::new(),
                volume_minima: Vec::new(),
                narrow: [Sweep::new(Direction::Down), Sweep::new(Direction::Up)],
                wide: [Sweep::new(Direction::Down), Sweep::new(Direction::Up)],
                unfiltered: Vec::new(),
                speckle: SpeckleScratch::default(),
            },
        })
    }

    pub fn params(&self) -> &SgmParams {
        &self.params
    }

    /// Disparity map of `left` against `right` (both rectified, same size).
    pub fn compute(
        &mut self,
        left: &GrayImage,
        right: &GrayImage,
    ) -> Result<DisparityMap, StereoError> {
        check_inputs(left, right, &self.params)?;
        let Self {
            params,
            pool,
            isa,
            workspace,
        } = self;
        let mut run = || compute_unchecked(left, right, params, *isa, workspace);
        Ok(match pool {
            Some(pool) => pool.install(run),
            None => run(),
        })
    }
}

fn check_inputs(
    left: &GrayImage,
    right: &GrayImage,
    params: &SgmParams,
) -> Result<(), StereoError> {
    left.check_len(ImageSide::Left)?;
    right.check_len(ImageSide::Right)?;
    if (left.width, left.height) != (right.width, right.height) {
        return Err(StereoError::SizeMismatch {
            left: (left.width, left.height),
            right: (right.width, right.height),
        });
    }
    let (width, height) = (left.width, left.height);
    let (window_w, window_h) = params.census_window;
    if width < window_w as usize || height < window_h as usize {
        return Err(StereoError::ImageTooSmall {
            width,
            height,
            window: params.census_window,
        });
    }
    // Every searched disparity must be able to land inside the image.
    let (min, count) = (
        i64::from(params.min_disparity),
        i64::from(params.num_disparities),
    );
    let width_i = i64::try_from(width).unwrap_or(i64::MAX);
    if count >= width_i || min <= -width_i || min + count > width_i {
        return Err(StereoError::DisparityRange {
            min_disparity: params.min_disparity,
            num_disparities: params.num_disparities,
            width,
        });
    }
    Ok(())
}

fn compute_unchecked(
    left: &GrayImage,
    right: &GrayImage,
    params: &SgmParams,
    isa: Isa,
    ws: &mut Workspace,
) -> DisparityMap {
    let (width, height) = (left.width, left.height);
    let pixels = width * height;
    let range = SearchRange {
        width,
        count: params.num_disparities as usize,
        min_disparity: params.min_disparity as isize,
    };
    let window = CensusWindow::new(params.census_window);

    ws.census_left.resize(pixels, 0);
    ws.census_right.resize(pixels, 0);
    let (census_left, census_right) = (&mut ws.census_left, &mut ws.census_right);
    let (padded_left, padded_right) = (&mut ws.padded_left, &mut ws.padded_right);
    let census = |image, padded: &mut _, out: &mut _| {
        census_transform(isa, image, width, height, window, padded, out)
    };
    rayon::join(
        || census(left.data, padded_left, census_left),
        || census(right.data, padded_right, census_right),
    );

    let input = SweepInput {
        range,
        penalties: Penalties {
            p1: params.p1,
            p2: params.p2,
            diagonals: params.paths == 8,
        },
        rules: SelectionRules {
            uniqueness_ratio: params.uniqueness_ratio,
            lr_max_diff: params.lr_max_diff,
            subpixel: params.subpixel,
        },
        census_left: &ws.census_left,
        census_right: &ws.census_right,
        out_of_view_cost: params.census_bits() as u8,
    };
    ws.volume_codes.resize(pixels * range.count, 0);
    ws.volume_minima.resize(pixels, 0);
    let mut disparity = vec![f32::NAN; pixels];
    let raw = if params.median_filter {
        ws.unfiltered.resize(pixels, f32::NAN);
        &mut ws.unfiltered
    } else {
        &mut disparity
    };
    let volume = VolumeRows {
        codes: &mut ws.volume_codes,
        minima: &mut ws.volume_minima,
    };
    if narrow_path_costs(params.p2, input.out_of_view_cost) {
        aggregate_and_select(isa, &input, &mut ws.narrow, volume, raw);
    } else {
        aggregate_and_select(isa, &input, &mut ws.wide, volume, raw);
    }

    if params.median_filter {
        median_3x3(isa, &ws.unfiltered, &mut disparity, width, height);
    }
    if params.speckle_window > 0 {
        remove_speckles(
            &mut disparity,
            width,
            params.speckle_window as usize,
            params.speckle_range,
            &mut ws.speckle,
        );
    }
    DisparityMap {
        width,
        height,
        data: disparity,
    }
}

/// Runs both sweeps (see `aggregate.rs`) and writes the raw disparities to `raw`.
fn aggregate_and_select<T: PathCost>(
    isa: Isa,
    input: &SweepInput,
    [down, up]: &mut [Sweep<T>; 2],
    volume: VolumeRows,
    raw: &mut [f32],
) {
    let SearchRange { width, count, .. } = input.range;
    let height = raw.len() / width;
    down.reset(input.range, input.penalties.diagonals);
    up.reset(input.range, input.penalties.diagonals);
    // Phase 1: each sweep aggregates its first half of the rows and stores the sums there.
    // Phase 2: each continues into the other half, where the other sweep's sums are waiting.
    let middle = height / 2;
    let (mut volume_top, mut volume_bottom) = volume.split_at(middle, width, count);
    rayon::join(
        || down.run(isa, input, 0..middle, volume_top.reborrow(), None),
        || up.run(isa, input, middle..height, volume_bottom.reborrow(), None),
    );
    let (raw_top, raw_bottom) = raw.split_at_mut(middle * width);
    rayon::join(
        || down.run(isa, input, middle..height, volume_bottom, Some(raw_bottom)),
        || up.run(isa, input, 0..middle, volume_top, Some(raw_top)),
    );
}

#[cfg(test)]
mod tests;
