//! End-to-end tests on synthetic scenes with exact ground truth.

use super::*;

/// Smooth random texture, continuous in `u` so a fractional shift is well defined:
/// three octaves of bilinearly interpolated lattice noise.
fn texture(u: f32, v: f32, seed: u32) -> f32 {
    fn lattice(x: i64, y: i64, seed: u32) -> f32 {
        let mut h = (x as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
            ^ (y as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
            ^ u64::from(seed).wrapping_mul(0x1656_67B1_9E37_79F9);
        h ^= h >> 29;
        h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
        h ^= h >> 32;
        (h & 0xFFFF) as f32 / 65536.0
    }
    fn bilinear(u: f32, v: f32, seed: u32) -> f32 {
        let (x0, y0) = (u.floor(), v.floor());
        let (fx, fy) = (u - x0, v - y0);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let top = lattice(x0, y0, seed) * (1.0 - fx) + lattice(x0 + 1, y0, seed) * fx;
        let bottom = lattice(x0, y0 + 1, seed) * (1.0 - fx) + lattice(x0 + 1, y0 + 1, seed) * fx;
        top * (1.0 - fy) + bottom * fy
    }
    0.5 * bilinear(u, v, seed)
        + 0.3 * bilinear(u / 2.0, v / 2.0, seed + 1)
        + 0.2 * bilinear(u / 4.0, v / 4.0, seed + 2)
}

fn to_u8(value: f32) -> u8 {
    (value * 255.0).round().clamp(0.0, 255.0) as u8
}

const W: usize = 160;
const H: usize = 120;
const BACKGROUND: f32 = 6.0;
const SQUARE: f32 = 18.0;
const SQUARE_X: std::ops::Range<usize> = 60..110;
const SQUARE_Y: std::ops::Range<usize> = 35..85;

/// Background plane at disparity 6 with a nearer square at disparity 18.
/// Returns left, right and the left ground truth.
fn square_scene() -> (Vec<u8>, Vec<u8>, Vec<f32>) {
    let (background, square) = (7, 42);
    let in_square = |x: f32, y: usize| {
        SQUARE_Y.contains(&y) && x >= SQUARE_X.start as f32 && x < SQUARE_X.end as f32
    };
    let mut left = Vec::with_capacity(W * H);
    let mut right = Vec::with_capacity(W * H);
    let mut truth = Vec::with_capacity(W * H);
    for y in 0..H {
        for x in 0..W {
            let (xf, yf) = (x as f32, y as f32);
            // Textures are indexed by left-image coordinates of the surface point.
            if in_square(xf, y) {
                left.push(to_u8(texture(xf, yf, square)));
                truth.push(SQUARE);
            } else {
                left.push(to_u8(texture(xf, yf, background)));
                truth.push(BACKGROUND);
            }
            right.push(if in_square(xf + SQUARE, y) {
                to_u8(texture(xf + SQUARE, yf, square))
            } else {
                to_u8(texture(xf + BACKGROUND, yf, background))
            });
        }
    }
    (left, right, truth)
}

/// Left pixels of the background hidden behind the square in the right image.
fn occluded(x: usize, y: usize) -> bool {
    let shift = (SQUARE - BACKGROUND) as usize;
    SQUARE_Y.contains(&y) && (SQUARE_X.start - shift..SQUARE_X.start).contains(&x)
}

fn test_params() -> SgmParams {
    SgmParams {
        num_disparities: 32,
        ..SgmParams::default()
    }
}

fn run(left: &[u8], right: &[u8], params: &SgmParams) -> DisparityMap {
    let left = GrayImage::new(W, H, left).unwrap();
    let right = GrayImage::new(W, H, right).unwrap();
    match_pair(&left, &right, params).unwrap()
}

#[test]
fn square_scene_within_one_pixel() {
    let (left, right, truth) = square_scene();
    for paths in [8, 4] {
        let map = run(
            &left,
            &right,
            &SgmParams {
                paths,
                ..test_params()
            },
        );
        let (mut good, mut total) = (0usize, 0usize);
        for y in 0..H {
            for x in 0..W {
                let gt = truth[y * W + x];
                // Pixels whose match lies outside the right image cannot be matched.
                if occluded(x, y) || (x as f32) < gt {
                    continue;
                }
                total += 1;
                good += usize::from(map.get(x, y).is_some_and(|d| (d - gt).abs() <= 1.0));
            }
        }
        let rate = good as f64 / total as f64;
        eprintln!("{paths} paths: {rate:.4} of non-occluded pixels within 1 px");
        // Measured: 0.992 with 8 paths, 0.996 with 4.
        assert!(
            rate >= 0.97,
            "{paths} paths: {rate:.4} of non-occluded pixels within 1 px"
        );
    }
}

#[test]
fn occluded_strip_is_invalidated_by_lr_check() {
    let (left, right, _) = square_scene();
    let count_invalid = |params: &SgmParams| {
        let map = run(&left, &right, params);
        let strip: Vec<_> = (0..W * H).filter(|i| occluded(i % W, i / W)).collect();
        strip.iter().filter(|&&i| map.data[i].is_nan()).count() as f64 / strip.len() as f64
    };
    // Only the LR check may act: uniqueness, median and speckle filters are off.
    let lr_only = SgmParams {
        uniqueness_ratio: 0.0,
        median_filter: false,
        speckle_window: 0,
        ..test_params()
    };
    let with_check = count_invalid(&lr_only);
    let without_check = count_invalid(&SgmParams {
        lr_max_diff: -1.0,
        ..lr_only.clone()
    });
    eprintln!("occluded strip invalid: {with_check:.3} with LR check, {without_check:.3} without");
    // Measured: 0.93 invalid with the check, 0 without.
    assert!(
        with_check >= 0.8,
        "LR check invalidated only {with_check:.3} of the strip"
    );
    assert_eq!(without_check, 0.0);
}

#[test]
fn subpixel_plane_recovered() {
    for disparity in [10.3f32, 10.5, 10.8] {
        let seed = 3;
        let mut left = Vec::with_capacity(W * H);
        let mut right = Vec::with_capacity(W * H);
        for y in 0..H {
            for x in 0..W {
                let (xf, yf) = (x as f32, y as f32);
                left.push(to_u8(texture(xf, yf, seed)));
                right.push(to_u8(texture(xf + disparity, yf, seed)));
            }
        }
        let map = run(&left, &right, &test_params());
        let mut errors: Vec<f32> = map
            .data
            .iter()
            .filter(|d| !d.is_nan())
            .map(|d| (d - disparity).abs())
            .collect();
        assert!(errors.len() > W * H * 3 / 4, "too few valid pixels");
        errors.sort_by(f32::total_cmp);
        let median = errors[errors.len() / 2];
        eprintln!(
            "disparity {disparity}: median error {median:.3}, {} valid",
            errors.len()
        );
        // Measured: 0.18 px at 10.3, 0.05 at 10.5, 0.14 at 10.8.
        assert!(
            median <= 0.22,
            "disparity {disparity}: median error {median}"
        );
    }
}

#[test]
fn thread_count_and_instruction_set_do_not_change_result() {
    let (left, right, _) = square_scene();
    let bits = |map: DisparityMap| map.data.iter().map(|d| d.to_bits()).collect::<Vec<_>>();
    let reference = bits(run(
        &left,
        &right,
        &SgmParams {
            threads: 1,
            ..test_params()
        },
    ));
    assert_eq!(
        bits(run(
            &left,
            &right,
            &SgmParams {
                threads: 2,
                ..test_params()
            }
        )),
        reference
    );
    assert_eq!(
        bits(run(
            &left,
            &right,
            &SgmParams {
                threads: 3,
                ..test_params()
            }
        )),
        reference
    );

    let params = test_params();
    let (left_image, right_image) = (
        GrayImage::new(W, H, &left).unwrap(),
        GrayImage::new(W, H, &right).unwrap(),
    );
    let mut matcher = SgmMatcher::new(params.clone()).unwrap();
    let portable = compute_unchecked(
        &left_image,
        &right_image,
        &params,
        Isa::portable(),
        &mut matcher.workspace,
    );
    assert_eq!(bits(portable), reference);
    // A reused matcher gives the same result as a fresh one.
    assert_eq!(
        bits(matcher.compute(&left_image, &right_image).unwrap()),
        reference
    );
}

#[test]
fn negative_min_disparity_and_odd_range() {
    let (left, right, truth) = square_scene();
    // Range [-3, 26): covers both depths; 29 is not a multiple of any vector width.
    let params = SgmParams {
        min_disparity: -3,
        num_disparities: 29,
        ..test_params()
    };
    let map = run(&left, &right, &params);
    let good = (0..W * H)
        .filter(|&i| map.data[i].is_finite() && (map.data[i] - truth[i]).abs() <= 1.0)
        .count();
    assert!(good as f64 > 0.85 * (W * H) as f64, "{good}");
}

#[test]
fn rgb_to_gray_uses_bt601() {
    let rgb = [255, 0, 0, 0, 255, 0, 0, 0, 255, 255, 255, 255, 10, 20, 30];
    assert_eq!(rgb_to_gray(&rgb, 5, 1).unwrap(), vec![76, 150, 29, 255, 18]);
    assert!(matches!(
        rgb_to_gray(&rgb, 2, 2),
        Err(StereoError::DataLength {
            expected: Some(12),
            actual: 15,
            ..
        })
    ));
}

#[test]
fn bad_inputs_return_typed_errors() {
    let data = vec![0u8; 40 * 30];
    let image = |w, h, len| GrayImage {
        width: w,
        height: h,
        data: &data[..len],
    };
    let params = SgmParams {
        num_disparities: 16,
        ..SgmParams::default()
    };
    let ok = image(40, 30, 1200);
    assert!(match_pair(&ok, &ok, &params).is_ok());

    assert!(matches!(
        match_pair(&ok, &image(30, 40, 1200), &params),
        Err(StereoError::SizeMismatch {
            left: (40, 30),
            right: (30, 40)
        })
    ));
    assert!(matches!(
        match_pair(&ok, &image(40, 30, 1199), &params),
        Err(StereoError::DataLength {
            side: ImageSide::Right,
            expected: Some(1200),
            actual: 1199
        })
    ));
    assert!(matches!(
        match_pair(&image(usize::MAX, 2, 0), &ok, &params),
        Err(StereoError::DataLength {
            side: ImageSide::Left,
            expected: None,
            ..
        })
    ));
    assert!(matches!(
        match_pair(&image(40, 5, 200), &image(40, 5, 200), &params),
        Err(StereoError::ImageTooSmall {
            width: 40,
            height: 5,
            window: (9, 7)
        })
    ));
    assert!(matches!(
        match_pair(&image(0, 0, 0), &image(0, 0, 0), &params),
        Err(StereoError::ImageTooSmall { .. })
    ));
    for (min_disparity, num_disparities) in [(0, 40), (0, 64), (30, 16), (-40, 8)] {
        let range = SgmParams {
            min_disparity,
            num_disparities,
            ..params.clone()
        };
        assert!(
            matches!(
                match_pair(&ok, &ok, &range),
                Err(StereoError::DisparityRange { .. })
            ),
            "range {min_disparity} + {num_disparities}"
        );
    }
    let zero = SgmParams {
        num_disparities: 0,
        ..params.clone()
    };
    assert!(matches!(
        match_pair(&ok, &ok, &zero),
        Err(StereoError::InvalidParam {
            field: "num_disparities",
            ..
        })
    ));
    let bad_p2 = SgmParams {
        p1: 50,
        p2: 10,
        ..params
    };
    let error = match_pair(&ok, &ok, &bad_p2).unwrap_err();
    assert!(error.to_string().contains("`p2`"), "{error}");
}
