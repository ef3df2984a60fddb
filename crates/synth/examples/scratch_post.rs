use synth::recognition::BenchmarkConfig;
use synth::{render_stereo, RenderOptions, Scene};
use vision::{window_disparity, RangePolicy, SgmParams};
fn main() {
    let config = BenchmarkConfig::mixed();
    let name = std::env::args()
        .nth(1)
        .unwrap_or("beacon_tower_blue".into());
    let i = config
        .landmarks
        .iter()
        .position(|l| l.name == name)
        .unwrap();
    let (enrol, query, az) = config.plan(i);
    let spec = &config.landmarks[i];
    let qaz: Vec<f64> = config.query_azimuths_deg.clone();
    for (what, crew, azs) in [("enrol", enrol, az.to_vec()), ("query", query, qaz)] {
        println!(
            "{what}: {} fx {} b {} dist {:.2} site {}",
            crew.preset.name,
            crew.preset.rig.fx,
            crew.preset.rig.baseline,
            crew.preset.distance,
            crew.site.name
        );
        for a in azs {
            let view = crew.preset.view_of(a.to_radians(), spec);
            let options = RenderOptions {
                supersample: config.supersample,
                shadows: config.shadows,
                sensor: crew.preset.sensor,
            };
            let frame = render_stereo(
                &Scene::new(&crew.site, spec),
                &crew.preset.rig,
                &view,
                &options,
            )
            .unwrap();
            let w = frame.window.unwrap();
            let (d, rep) = window_disparity(
                &frame.left,
                &frame.right,
                &frame.rig.camera(),
                w,
                &SgmParams::default(),
                RangePolicy::Auto,
            )
            .unwrap();
            let (mut n, mut v, mut good, mut pn, mut pv, mut pgood) = (0, 0, 0, 0, 0, 0);
            for (k, &m) in frame.landmark_mask.iter().enumerate() {
                if !m {
                    continue;
                }
                let px = &frame.left.data[3 * k..3 * k + 3];
                let post = if name.contains("blue") {
                    px[2] as i32 > px[0] as i32 + 25
                } else {
                    px[0] as i32 > px[2] as i32 + 40 && (px[1] as i32) < (px[0] as i32) - 40
                };
                let ok = d[k].is_finite();
                let g = ok && (d[k] - frame.disparity[k]).abs() <= 2.0;
                n += 1;
                v += ok as i32;
                good += g as i32;
                if post {
                    pn += 1;
                    pv += ok as i32;
                    pgood += g as i32;
                }
            }
            println!("  az {a:6.1} win {}x{} range {}+{} landmark px {n} valid {:.0}% good {:.0}% | post px {pn} valid {:.0}% good {:.0}%",
                w.w, w.h, rep.min_disparity, rep.num_disparities, 100.0 * v as f64 / n as f64, 100.0 * good as f64 / n as f64,
                100.0 * pv as f64 / pn.max(1) as f64, 100.0 * pgood as f64 / pn.max(1) as f64);
        }
    }
}
