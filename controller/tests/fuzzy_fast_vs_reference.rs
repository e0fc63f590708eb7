//! The fast `FuzzyTuner::infer` (four active rules, closed-form centroid)
//! against the straightforward implementation it replaced, kept here verbatim
//! as the reference: memberships of all seven sets, Mamdani min/max over all
//! 49 rules, and a centroid that enumerates and sorts every breakpoint of the
//! aggregate on each unit interval and integrates the trapezoids. They must
//! agree within 1e-12 on a dense grid including the edges, the exact set
//! peaks, the midpoints and inputs beyond the universe.

use controller::law::fuzzy::{self, FuzzyTuner, UNIVERSE};

fn ref_memberships(x: f64) -> [f64; 7] {
    let mut mu = [0.0; 7];
    let u = x.clamp(-UNIVERSE, UNIVERSE) + UNIVERSE;
    let k = (u.floor() as usize).min(5);
    let s = u - k as f64;
    mu[k] = 1.0 - s;
    mu[k + 1] = s;
    mu
}

fn ref_clip_levels(t: &FuzzyTuner, e: f64, ec: f64) -> [[f64; 7]; 3] {
    let me = ref_memberships(e);
    let mc = ref_memberships(ec);
    let mut lambda = [[0.0f64; 7]; 3];
    for (i, &a) in me.iter().enumerate() {
        if a == 0.0 {
            continue;
        }
        for (j, &b) in mc.iter().enumerate() {
            if b == 0.0 {
                continue;
            }
            let w = a.min(b);
            for (o, l) in lambda.iter_mut().enumerate() {
                let r = t.rules[i][j][o] as usize;
                l[r] = l[r].max(w);
            }
        }
    }
    lambda
}

fn ref_centroid(lambda: &[f64; 7]) -> f64 {
    let mut area = 0.0;
    let mut moment = 0.0;
    for k in 0..6 {
        let (la, lb) = (lambda[k], lambda[k + 1]);
        if la == 0.0 && lb == 0.0 {
            continue;
        }
        let mut bp = [0.0, 1.0, 0.5, 1.0 - la, lb, la, 1.0 - lb];
        bp.sort_unstable_by(f64::total_cmp);
        let f = |s: f64| la.min(1.0 - s).max(lb.min(s));
        let a = k as f64 - UNIVERSE;
        for w in bp.windows(2) {
            let (s0, s1) = (w[0].clamp(0.0, 1.0), w[1].clamp(0.0, 1.0));
            let d = s1 - s0;
            if d <= 0.0 {
                continue;
            }
            let (f0, f1) = (f(s0), f(s1));
            let (z0, z1) = (a + s0, a + s1);
            area += 0.5 * (f0 + f1) * d;
            moment += d * (f0 * (2.0 * z0 + z1) + f1 * (z0 + 2.0 * z1)) / 6.0;
        }
    }
    if area > 0.0 {
        moment / area
    } else {
        0.0
    }
}

fn ref_infer(t: &FuzzyTuner, e: f64, ec: f64) -> [f64; 3] {
    if !(e.is_finite() && ec.is_finite()) {
        return [0.0; 3];
    }
    let lambda = ref_clip_levels(t, e, ec);
    let mut out = [0.0; 3];
    for (o, v) in out.iter_mut().enumerate() {
        *v = ref_centroid(&lambda[o]) * t.ranges[o] / UNIVERSE;
    }
    out
}

/// Inputs to test: a dense uniform grid over [−3.5, 3.5] (step 0.0125, so it
/// lands on every peak, midpoint and both edges exactly), the peaks and
/// midpoints nudged by ±1 ulp and ±1e-9, and far-out values.
fn inputs() -> Vec<f64> {
    let mut v: Vec<f64> = (-280..=280).map(|i| f64::from(i) * 0.0125).collect();
    for k in -6..=6 {
        let p = f64::from(k) * 0.5;
        v.extend([
            p,
            p + 1e-9,
            p - 1e-9,
            f64::from_bits(p.to_bits() + 1),
            f64::from_bits(p.to_bits().wrapping_sub(1)),
            p + 0.123_456_789,
        ]);
    }
    v.extend([-1e300, 1e300, -3.0, 3.0, 3.0 - 1e-15, -3.0 + 1e-15]);
    v.retain(|x| x.is_finite());
    v
}

#[test]
fn clip_levels_are_bit_identical_to_the_49_rule_scan() {
    let t = FuzzyTuner::paper();
    let xs = inputs();
    for &e in &xs {
        for &ec in &xs {
            assert_eq!(
                t.clip_levels(e, ec),
                ref_clip_levels(&t, e, ec),
                "e={e} ec={ec}"
            );
        }
    }
}

#[test]
fn fast_inference_agrees_with_reference_within_1e_12() {
    let t = FuzzyTuner::paper();
    let xs = inputs();
    let mut worst: f64 = 0.0;
    let mut n = 0u64;
    for &e in &xs {
        for &ec in &xs {
            let a = t.infer(e, ec);
            let b = ref_infer(&t, e, ec);
            for o in 0..3 {
                let d = (a[o] - b[o]).abs();
                worst = worst.max(d);
                assert!(
                    d <= 1e-12,
                    "e={e} ec={ec} o={o}: fast {} ref {}",
                    a[o],
                    b[o]
                );
            }
            n += 1;
        }
    }
    eprintln!("{n} input pairs, worst |fast − reference| = {worst:e}");
    assert!(n > 400_000);
}

#[test]
fn closed_form_centroid_matches_reference_on_arbitrary_clip_levels() {
    // Clip-level vectors the rule table never produces (up to seven non-zero,
    // non-adjacent, above and below 1/2), from a fixed LCG: the closed form
    // must hold for any λ in [0, 1]^7, not only the table's.
    let mut s: u64 = 0x2545_f491_4f6c_dd1d;
    let mut next = || {
        s = s
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    for case in 0..200_000 {
        let mut l = [0.0; 7];
        for x in l.iter_mut() {
            let r = next();
            // A third zero, some exactly 1/2 or 1, the rest uniform.
            *x = match (r * 10.0) as u32 {
                0..=2 => 0.0,
                3 => 0.5,
                4 => 1.0,
                _ => next(),
            };
        }
        let (a, b) = (fuzzy::centroid(&l), ref_centroid(&l));
        assert!((a - b).abs() <= 1e-12, "case {case} λ={l:?}: {a} vs {b}");
    }
    assert_eq!(fuzzy::centroid(&[0.0; 7]), 0.0);
}

#[test]
fn non_finite_inputs_give_zeros_like_the_reference() {
    let t = FuzzyTuner::paper();
    for (e, ec) in [
        (f64::NAN, 0.0),
        (0.0, f64::NAN),
        (f64::INFINITY, 1.0),
        (1.0, f64::NEG_INFINITY),
    ] {
        assert_eq!(t.infer(e, ec), [0.0; 3]);
        assert_eq!(ref_infer(&t, e, ec), [0.0; 3]);
    }
}
