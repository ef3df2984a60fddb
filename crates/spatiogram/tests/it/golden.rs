//! Hand-computed values for ψ and ρ, with their derivations.

use spatiogram::{
    rho_channels, similarity, Bin, Channel, Combine, Component, Gaussian, Measure, Mixture, Scheme,
    SimilarityParams, Spatiogram,
};

fn iso(mean: [f64; 3], var: f64) -> Gaussian {
    Gaussian::new(mean, [var, 0.0, 0.0, var, 0.0, var]).unwrap()
}

/// ψ of N(0, 0.01 I) and N((0.3, 0, 0), 0.04 I).
///
/// S = (Σ + Σ')/2 = 0.025 I, Δμ = (0.3, 0, 0).
/// Prefactor |Σ|^¼ |Σ'|^¼ / |S|^½ = (1e-6)^¼ (6.4e-5)^¼ / (1.5625e-5)^½
///   = 0.0316228 · 0.0894427 / 0.00395285 = 0.8^{3/2} = 0.7155417528.
/// (Per axis: 2σσ'/(σ²+σ'²) = 2·0.1·0.2/0.05 = 0.8, to the power 3/2 for d = 3.)
/// Exponent −⅛ ΔμᵀS⁻¹Δμ = −⅛ · 0.09 / 0.025 = −0.45, exp(−0.45) = 0.6376281516.
/// ψ = 0.7155417528 · 0.6376281516 = 0.456249565246.
const PSI_GOLDEN: f64 = 0.456_249_565_246_025;

#[test]
fn psi_of_two_isotropic_gaussians() {
    let a = iso([0.0; 3], 0.01);
    let b = iso([0.3, 0.0, 0.0], 0.04);
    assert!((a.bhattacharyya(&b) - PSI_GOLDEN).abs() < 1e-12);
    assert!((b.bhattacharyya(&a) - PSI_GOLDEN).abs() < 1e-12);
    assert!((a.bhattacharyya(&a) - 1.0).abs() < 1e-15);
}

/// The SPEC's first form, 2^d (2π)^{d/2} |ΣΣ'|^¼ N(μ; μ', 2(Σ+Σ')), computed
/// independently with nalgebra, equals the kernel's value; the paper's printed
/// constant 2(2π)^½ would give ψ(p, p) = 1/(8π) instead of 1.
#[test]
fn psi_matches_the_density_form_with_the_corrected_constant() {
    let a = Gaussian::new([0.1, 0.2, -0.1], [0.02, 0.003, -0.001, 0.015, 0.002, 0.03]).unwrap();
    let b = Gaussian::new([0.25, 0.1, 0.05], [0.04, -0.002, 0.004, 0.01, 0.0, 0.02]).unwrap();
    let density_form = |a: &Gaussian, b: &Gaussian, constant: f64| {
        let c = 2.0 * (a.cov() + b.cov());
        let d = a.mean() - b.mean();
        let normal = (-0.5 * (d.transpose() * c.try_inverse().unwrap() * d)[0]).exp()
            / ((2.0 * std::f64::consts::PI).powf(1.5) * c.determinant().sqrt());
        constant * (a.cov().determinant() * b.cov().determinant()).powf(0.25) * normal
    };
    let corrected = 8.0 * (2.0 * std::f64::consts::PI).powf(1.5);
    assert!((density_form(&a, &b, corrected) - a.bhattacharyya(&b)).abs() < 1e-12);
    assert!((density_form(&a, &a, corrected) - 1.0).abs() < 1e-12);
    let printed = 2.0 * (2.0 * std::f64::consts::PI).sqrt();
    assert!((density_form(&a, &a, printed) - 1.0 / (8.0 * std::f64::consts::PI)).abs() < 1e-12);
}

fn channel(bins: Vec<(u16, f64, Mixture)>) -> Channel {
    Channel::new(
        bins.into_iter()
            .map(|(i, n, m)| Bin::new(i, n, m).unwrap())
            .collect(),
    )
    .unwrap()
}

/// h:  r {10: 1.0, N(0, .01I)}  g {10: .5, N(0, .01I); 11: .5, N((0,.2,0), .01I)}  Y {5: 1.0}
/// h': r {10: 1.0, N((.3,0,0), .04I)}  g {10: 1.0, N(0, .01I)}  Y {6: 1.0}
///
/// ρ_r = √(1·1) ψ = 0.456249565246 (the pair above);
/// ρ_g = √(.5·1) ψ(identical) = 0.707106781187 (bin 11 is empty in h');
/// ρ_Y = 0 (no shared bin).
/// ρ (mean) = (0.456249565246 + 0.707106781187) / 3 = 0.387785448811; product = 0.
#[test]
fn rho_of_a_tiny_example() {
    let s = Scheme::default();
    let g0 = iso([0.0; 3], 0.01);
    let h = Spatiogram::new(
        s.clone(),
        100,
        vec![
            channel(vec![(10, 1.0, Mixture::single(g0))]),
            channel(vec![
                (10, 0.5, Mixture::single(g0)),
                (11, 0.5, Mixture::single(iso([0.0, 0.2, 0.0], 0.01))),
            ]),
            channel(vec![(5, 1.0, Mixture::single(g0))]),
        ],
    )
    .unwrap();
    let h2 = Spatiogram::new(
        s,
        100,
        vec![
            channel(vec![(10, 1.0, Mixture::single(iso([0.3, 0.0, 0.0], 0.04)))]),
            channel(vec![(10, 1.0, Mixture::single(g0))]),
            channel(vec![(6, 1.0, Mixture::single(g0))]),
        ],
    )
    .unwrap();
    let rc = rho_channels(&h, &h2).unwrap();
    assert!((rc[0] - PSI_GOLDEN).abs() < 1e-12);
    assert!((rc[1] - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12);
    assert_eq!(rc[2], 0.0);
    let raw = SimilarityParams {
        measure: Measure::Raw,
        combine: Combine::Mean,
    };
    assert!((similarity(&h, &h2, raw).unwrap() - 0.387_785_448_810_857_6).abs() < 1e-12);
    let product = SimilarityParams {
        combine: Combine::Product,
        ..raw
    };
    assert_eq!(similarity(&h, &h2, product).unwrap(), 0.0);
}

/// ψᵐᵐ of m = ½N(0, .01I) + ½N((.2,0,0), .01I) against N(0, .01I):
/// equal covariances make the prefactor 1, ψ = exp(−⅛·0.04/0.01) = e^{−½} = 0.606530659713,
/// so ψᵐᵐ = ½·1 + ½·0.606530659713 = 0.803265329856; and ψᵐᵐ(m, m) =
/// ¼(1 + 1 + 2·0.606530659713) = 0.803265329856 < 1, which is why ρ̂ exists.
/// One-bin channels then give ρ = ψᵐᵐ, ρ(h,h) = 0.80327, ρ̂ = 0.80327/√(0.80327·1) = 0.896251.
#[test]
fn mixture_bins_and_normalisation() {
    let s = Scheme::default();
    let mix = Mixture::new(vec![
        Component {
            weight: 0.5,
            gaussian: iso([0.0; 3], 0.01),
        },
        Component {
            weight: 0.5,
            gaussian: iso([0.2, 0.0, 0.0], 0.01),
        },
    ])
    .unwrap();
    let one = |m: Mixture| channel(vec![(3, 1.0, m)]);
    let h = Spatiogram::new(
        s.clone(),
        10,
        vec![one(mix.clone()), one(mix.clone()), one(mix)],
    )
    .unwrap();
    let single = Mixture::single(iso([0.0; 3], 0.01));
    let h2 = Spatiogram::new(
        s,
        10,
        vec![one(single.clone()), one(single.clone()), one(single)],
    )
    .unwrap();
    let raw = SimilarityParams {
        measure: Measure::Raw,
        ..Default::default()
    };
    let psi_mm = 0.5 + 0.5 * (-0.5f64).exp();
    assert!((similarity(&h, &h2, raw).unwrap() - psi_mm).abs() < 1e-12);
    assert!((similarity(&h, &h, raw).unwrap() - psi_mm).abs() < 1e-12);
    let normalized = similarity(&h, &h2, SimilarityParams::default()).unwrap();
    assert!((normalized - psi_mm / psi_mm.sqrt()).abs() < 1e-12);
    assert!((similarity(&h, &h, SimilarityParams::default()).unwrap() - 1.0).abs() < 1e-12);
}

/// Colour weighting, by hand (every channel alike, single Gaussians of .01 I):
/// the query q has bin 1 (n .6) at 0 and bin 2 (n .4) at (0, .5, 0); the right
/// landmark has both bins, each 0.16 m off along x; a lookalike has only bin 1
/// (n 1), exactly at 0.
///
/// Right: ψ = exp(−⅛ · 0.0256 / 0.01) = e^{−0.32} = 0.726149 in both bins, so
/// ρ̂ = (.6 + .4) ψ = 0.726149 and B = .6 + .4 = 1: colour-weighted 0.726149.
/// Lookalike: ρ̂ = √.6 · 1 = 0.774597 (it wins under ρ̂), B = √.6, so
/// colour-weighted = √.6 · .6^¼ = .6^¾ = 0.681732: the right landmark wins.
#[test]
fn colour_weighting_ranks_the_landmark_whose_colours_agree_above_a_closer_shape() {
    let s = Scheme::rgyn(8).unwrap();
    let three = |bins: Vec<(u16, f64, Mixture)>| -> Spatiogram {
        Spatiogram::new(
            s.clone(),
            100,
            (0..3).map(|_| channel(bins.clone())).collect(),
        )
        .unwrap()
    };
    let at = |x: f64, y: f64| Mixture::single(iso([x, y, 0.0], 0.01));
    let query = three(vec![(1, 0.6, at(0.0, 0.0)), (2, 0.4, at(0.0, 0.5))]);
    let right = three(vec![(1, 0.6, at(0.16, 0.0)), (2, 0.4, at(0.16, 0.5))]);
    let lookalike = three(vec![(1, 1.0, at(0.0, 0.0))]);
    let score = |entry: &Spatiogram, measure| {
        let params = SimilarityParams {
            measure,
            ..Default::default()
        };
        similarity(&query, entry, params).unwrap()
    };
    let psi = (-0.32f64).exp();
    assert!((score(&right, Measure::Normalized) - psi).abs() < 1e-12);
    assert!((score(&lookalike, Measure::Normalized) - 0.6f64.sqrt()).abs() < 1e-12);
    assert!((score(&right, Measure::ColourWeighted) - psi).abs() < 1e-12);
    assert!((score(&lookalike, Measure::ColourWeighted) - 0.6f64.powf(0.75)).abs() < 1e-12);
    assert!(score(&lookalike, Measure::Normalized) > score(&right, Measure::Normalized));
    assert!(score(&right, Measure::ColourWeighted) > score(&lookalike, Measure::ColourWeighted));
    // identical spatiograms still score 1
    assert!((score(&query, Measure::ColourWeighted) - 1.0).abs() < 1e-12);
}
