//! The paper's qualitative claims, reproduced on synthetic point clouds.

use spatiogram::{build_spatiogram, BinModel, BuildParams, SimilarityParams, Spatiogram};

use spatiogram::rng::SplitMix64 as Rng;
use synth::random::rng as seeded;

fn normal(rng: &mut Rng) -> f64 {
    let u1 = rng.next_f64().max(1e-300);
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * rng.next_f64()).cos()
}

/// `count` points around `centre` with per-axis spread `sigma`, all of one colour.
fn blob(rng: &mut Rng, centre: [f64; 3], sigma: [f64; 3], count: usize) -> Vec<[f64; 3]> {
    (0..count)
        .map(|_| std::array::from_fn(|i| centre[i] + sigma[i] * normal(rng)))
        .collect()
}

fn build(points: &[[f64; 3]], colours: &[[u8; 3]], model: BinModel) -> Spatiogram {
    let values: Vec<f64> = colours
        .iter()
        .flat_map(|&[r, g, b]| spatiogram::rgy_of_rgb(r, g, b))
        .collect();
    let params = BuildParams {
        model,
        ..BuildParams::default()
    };
    build_spatiogram(points, &values, &params).unwrap()
}

const YELLOW: [u8; 3] = [230, 200, 40];
const GREY: [u8; 3] = [110, 110, 110];

/// Fig. 2(c) vs 2(d): the yellow wheels are one centred Gaussian in the single
/// spatiogram but separate components in the mixture.
#[test]
fn two_yellow_wheels_become_two_components() {
    let mut rng = seeded(7);
    let left = [-0.3, 0.1, 0.0];
    let right = [0.3, 0.1, 0.0];
    let mut points = blob(&mut rng, left, [0.03; 3], 600);
    points.extend(blob(&mut rng, right, [0.03; 3], 600));
    let colours = vec![YELLOW; points.len()];

    let single = build(&points, &colours, BinModel::Single);
    let y_bin = &single.channels()[2].bins()[0];
    let mean = y_bin.mixture().components()[0].gaussian.mean_array();
    assert!(
        mean[0].abs() < 0.02,
        "single Gaussian sits between the wheels: {mean:?}"
    );

    let two = build(&points, &colours, BinModel::Mixture { m: 2 });
    for channel in two.channels() {
        let comps = channel.bins()[0].mixture().components();
        assert_eq!(comps.len(), 2);
        let mut xs: Vec<f64> = comps.iter().map(|c| c.gaussian.mean_array()[0]).collect();
        xs.sort_by(f64::total_cmp);
        assert!(
            (xs[0] + 0.3).abs() < 0.01 && (xs[1] - 0.3).abs() < 0.01,
            "{xs:?}"
        );
        for c in comps {
            assert!((c.weight - 0.5).abs() < 0.01);
            // each component is as tight as a wheel, not as wide as the pair
            assert!(c.gaussian.cov_upper()[0] < 0.002);
        }
    }

    // With the default m = 4 the wheels may be split further, but no component
    // sits in the empty space between them and both wheels are covered.
    let four = build(&points, &colours, BinModel::default());
    let comps = four.channels()[2].bins()[0].mixture().components();
    let near = |c: &[f64; 3]| (c[0] - left[0]).abs().min((c[0] - right[0]).abs());
    assert!(comps.iter().all(|c| near(&c.gaussian.mean_array()) < 0.06));
    let left_weight: f64 = comps
        .iter()
        .filter(|c| c.gaussian.mean_array()[0] < 0.0)
        .map(|c| c.weight)
        .sum();
    assert!((left_weight - 0.5).abs() < 0.02, "{left_weight}");
}

/// Two lookalikes: the same grey body, and yellow either as two wheels or as one
/// bar whose single-Gaussian moments match the wheels'. The single-Gaussian
/// spatiogram can barely tell them apart; the mixture can (paper §III.C, point 1).
#[test]
fn mixtures_separate_lookalikes_better_than_single_gaussians() {
    let body = |rng: &mut Rng| blob(rng, [0.0, 0.45, 0.0], [0.3, 0.15, 0.2], 1500);
    let wheels = |seed: u64| {
        let mut rng = seeded(seed);
        let mut pts = body(&mut rng);
        let n_body = pts.len();
        pts.extend(blob(&mut rng, [-0.4, 0.1, 0.1], [0.05; 3], 400));
        pts.extend(blob(&mut rng, [0.4, 0.1, 0.1], [0.05; 3], 400));
        let mut colours = vec![GREY; n_body];
        colours.resize(pts.len(), YELLOW);
        (pts, colours)
    };
    let bar = |seed: u64| {
        let mut rng = seeded(seed);
        let mut pts = body(&mut rng);
        let n_body = pts.len();
        // uniform in x over ±a with a²/3 = 0.4² + 0.05² matches the wheels' x variance
        let a = (3.0f64 * (0.16 + 0.0025)).sqrt();
        for _ in 0..800 {
            pts.push([
                rng.range(-a, a),
                0.1 + 0.05 * normal(&mut rng),
                0.1 + 0.05 * normal(&mut rng),
            ]);
        }
        let mut colours = vec![GREY; n_body];
        colours.resize(pts.len(), YELLOW);
        (pts, colours)
    };
    let gap = |model: BinModel| {
        let (p1, c1) = wheels(1);
        let (p2, c2) = wheels(2);
        let (p3, c3) = bar(3);
        let (a1, a2, b) = (
            build(&p1, &c1, model),
            build(&p2, &c2, model),
            build(&p3, &c3, model),
        );
        let p = SimilarityParams::default();
        let same = spatiogram::similarity(&a1, &a2, p).unwrap();
        let lookalike = spatiogram::similarity(&a1, &b, p).unwrap();
        (same, lookalike)
    };
    let (same_single, look_single) = gap(BinModel::Single);
    let (same_mix, look_mix) = gap(BinModel::default());
    eprintln!("single: same {same_single:.4} lookalike {look_single:.4}; mixture: same {same_mix:.4} lookalike {look_mix:.4}");
    assert!(
        same_single > 0.99 && look_single > 0.97,
        "the single model is fooled"
    );
    assert!(
        same_mix > 0.9,
        "the mixture still recognises the same object"
    );
    assert!(
        same_mix - look_mix > 3.0 * (same_single - look_single),
        "mixture gap {} vs single gap {}",
        same_mix - look_mix,
        same_single - look_single
    );
}
