//! The exact centroid of `FuzzyTuner::infer` against an independently written
//! brute force: Mamdani min/max over all 49 rules evaluated point by point on
//! a 10 001-point grid of each output universe, centroid by the trapezoid rule.

use controller::law::fuzzy::FuzzyTuner;

/// Triangle with shoulders, written from scratch (peak `p`, half-width 1,
/// NB/PB saturate beyond the universe edges).
fn tri(x: f64, p: f64) -> f64 {
    let x = x.clamp(-3.0, 3.0);
    (1.0 - (x - p).abs()).max(0.0)
}

fn brute(t: &FuzzyTuner, e: f64, ec: f64) -> [f64; 3] {
    let n = 10_001;
    let mut out = [0.0; 3];
    for (o, v) in out.iter_mut().enumerate() {
        let r = t.ranges[o];
        let (mut area, mut moment) = (0.0, 0.0);
        for k in 0..n {
            let z = -r + 2.0 * r * k as f64 / (n - 1) as f64;
            let zu = z * 3.0 / r; // on [−3, 3]
            let mut mu: f64 = 0.0;
            for i in 0..7 {
                for j in 0..7 {
                    let w = tri(e, i as f64 - 3.0).min(tri(ec, j as f64 - 3.0));
                    let c = t.rules[i][j][o] as f64 - 3.0;
                    mu = mu.max(w.min(tri(zu, c)));
                }
            }
            let wgt = if k == 0 || k == n - 1 { 0.5 } else { 1.0 };
            area += wgt * mu;
            moment += wgt * mu * z;
        }
        *v = moment / area;
    }
    out
}

#[test]
fn exact_centroid_agrees_with_brute_force_within_1e_6() {
    let t = FuzzyTuner::paper();
    let mut worst: f64 = 0.0;
    // A 13 × 13 grid including peaks, midpoints, edges and off-grid values.
    for a in 0..13 {
        for b in 0..13 {
            let e = -3.3 + 6.6 * f64::from(a) / 12.0 + 0.0123;
            let ec = -3.2 + 6.4 * f64::from(b) / 12.0 - 0.0071;
            let x = t.infer(e, ec);
            let y = brute(&t, e, ec);
            for o in 0..3 {
                worst = worst.max((x[o] - y[o]).abs());
                assert!((x[o] - y[o]).abs() < 1e-6, "e={e} ec={ec} o={o}: exact {} brute {}", x[o], y[o]);
            }
        }
    }
    eprintln!("worst |exact − brute| = {worst:e}");
}

#[test]
fn surface_is_continuous() {
    let t = FuzzyTuner::paper();
    let h = 1e-7;
    for a in -30..=30 {
        for b in -30..=30 {
            let (e, ec) = (f64::from(a) * 0.1, f64::from(b) * 0.1);
            let x = t.infer(e, ec);
            let y = t.infer(e + h, ec + h);
            for o in 0..3 {
                assert!((x[o] - y[o]).abs() < 1e-4 * t.ranges[o], "jump at e={e} ec={ec}");
            }
        }
    }
}
