//! Fuzzy gain tuner of the paper's section 3: inputs e and ec on [−3, 3],
//! seven triangular sets NB … PB, the 49 rules of Table 2, Mamdani min/max
//! inference and centre-of-gravity defuzzification onto ΔKp ∈ [−0.3, 0.3],
//! ΔKi ∈ [−0.06, 0.06] and ΔKd ∈ [−3, 3].
//!
//! Membership functions (input and output universes alike): triangles of
//! half-width one universe unit peaking at −3, −2, …, 3, with shoulders: NB is
//! 1 at and below −3, PB is 1 at and above 3. An input outside [−3, 3] is
//! therefore the same as the input clamped to the edge, and exactly one or two
//! sets are non-zero for any input, with memberships summing to 1: at least one
//! rule always fires (strength >= 0.5·0.5). The centroid is integrated over
//! the output universe [−3, 3] (shoulders do not extend it), computed exactly:
//! the aggregated membership is piecewise linear and every breakpoint is
//! enumerated. A non-finite input gives a zero correction.

/// Index of a linguistic value: NB = 0 … PB = 6 (peak at index − 3).
pub type Term = u8;

/// Negative big.
pub const NB: Term = 0;
/// Negative middle.
pub const NM: Term = 1;
/// Negative small.
pub const NS: Term = 2;
/// Zero.
pub const ZO: Term = 3;
/// Positive small.
pub const PS: Term = 4;
/// Positive middle.
pub const PM: Term = 5;
/// Positive big.
pub const PB: Term = 6;

/// Names of the terms, by index.
pub const TERM_NAMES: [&str; 7] = ["NB", "NM", "NS", "ZO", "PS", "PM", "PB"];

/// Half-width of the universes [−3, 3] (all three inputs and outputs are
/// computed on [−3, 3] and then scaled to their own range).
pub const UNIVERSE: f64 = 3.0;

/// The paper's output ranges: ΔKp, ΔKi, ΔKd lie in ±these.
pub const PAPER_OUTPUT_RANGES: [f64; 3] = [0.3, 0.06, 3.0];

/// Table 2 of the paper, typed once: `TABLE2[e][ec] = [ΔKp, ΔKi, ΔKd]`,
/// rows e = NB … PB, columns ec = NB … PB.
pub const TABLE2: [[[Term; 3]; 7]; 7] = [
    // e = NB
    [[PB, NB, PS], [PB, NB, NS], [PM, NM, NB], [PM, NM, NB], [PS, NS, NB], [ZO, ZO, NM], [ZO, ZO, PS]],
    // e = NM
    [[PB, NB, PS], [PB, NB, NS], [PM, NM, NB], [PS, NS, NM], [PS, NS, NM], [ZO, ZO, NS], [NS, ZO, ZO]],
    // e = NS
    [[PM, NM, ZO], [PM, NM, NS], [PS, NS, NM], [PS, NS, NM], [ZO, ZO, NS], [NS, PS, NS], [NS, PS, ZO]],
    // e = ZO
    [[PM, NM, ZO], [PM, NM, NS], [PS, NS, NS], [ZO, ZO, NS], [NS, PS, NS], [NM, PM, NS], [NM, PM, ZO]],
    // e = PS
    [[PS, NM, ZO], [PS, NS, ZO], [ZO, ZO, ZO], [NS, PS, ZO], [NS, PS, ZO], [NM, PM, ZO], [NM, PB, ZO]],
    // e = PM
    [[PS, ZO, PB], [ZO, ZO, NS], [NS, PS, PS], [NM, PS, PS], [NM, PM, PS], [NM, PB, PS], [NB, PB, PB]],
    // e = PB
    [[ZO, ZO, PB], [ZO, ZO, PM], [NM, PS, PM], [NM, PM, PM], [NM, PM, PS], [NB, PB, PS], [NB, PB, PB]],
];

/// Memberships of `x` in the seven input sets (shoulders at both ends).
/// At most two entries are non-zero and they sum to 1.
pub fn memberships(x: f64) -> [f64; 7] {
    let mut mu = [0.0; 7];
    let u = x.clamp(-UNIVERSE, UNIVERSE) + UNIVERSE; // 0 ..= 6
    let k = (u.floor() as usize).min(5);
    let s = u - k as f64; // 0 ..= 1
    mu[k] = 1.0 - s;
    mu[k + 1] = s;
    mu
}

/// The fuzzy tuner: a rule table and the output ranges.
#[derive(Debug, Clone, PartialEq)]
pub struct FuzzyTuner {
    /// `rules[e][ec] = [ΔKp, ΔKi, ΔKd]` terms.
    pub rules: [[[Term; 3]; 7]; 7],
    /// Output half-ranges (ΔKp, ΔKi, ΔKd).
    pub ranges: [f64; 3],
}

impl FuzzyTuner {
    /// Table 2 with the paper's universes.
    pub fn paper() -> Self {
        Self {
            rules: TABLE2,
            ranges: PAPER_OUTPUT_RANGES,
        }
    }

    /// Clip levels of the seven output sets of output `o` (0 = ΔKp, 1 = ΔKi,
    /// 2 = ΔKd) for inputs on [−3, 3]: Mamdani min for "and", max over rules.
    pub fn clip_levels(&self, e: f64, ec: f64, o: usize) -> [f64; 7] {
        let me = memberships(e);
        let mc = memberships(ec);
        let mut lambda = [0.0f64; 7];
        for (i, &a) in me.iter().enumerate() {
            if a == 0.0 {
                continue;
            }
            for (j, &b) in mc.iter().enumerate() {
                if b == 0.0 {
                    continue;
                }
                let t = self.rules[i][j][o] as usize;
                lambda[t] = lambda[t].max(a.min(b));
            }
        }
        lambda
    }

    /// (ΔKp, ΔKi, ΔKd) on the output universes for e, ec on [−3, 3] (values
    /// beyond are treated as the edge; non-finite inputs give zeros).
    pub fn infer(&self, e: f64, ec: f64) -> [f64; 3] {
        if !(e.is_finite() && ec.is_finite()) {
            return [0.0; 3];
        }
        let mut out = [0.0; 3];
        for (o, v) in out.iter_mut().enumerate() {
            let lambda = self.clip_levels(e, ec, o);
            *v = centroid(&lambda) * self.ranges[o] / UNIVERSE;
        }
        out
    }
}

/// Exact centre of gravity on [−3, 3] of `max_k min(λ_k, T_k(z))`, where T_k
/// is the triangle peaking at k − 3. Zero if every λ is zero.
pub fn centroid(lambda: &[f64; 7]) -> f64 {
    let mut area = 0.0;
    let mut moment = 0.0;
    for k in 0..6 {
        let (la, lb) = (lambda[k], lambda[k + 1]);
        if la == 0.0 && lb == 0.0 {
            continue;
        }
        // On [a, a + 1], s = z − a: f(s) = max(min(la, 1 − s), min(lb, s)).
        // Every kink of f is among these candidates.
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn memberships_sum_to_one_with_shoulders() {
        for i in -500..=500 {
            let x = f64::from(i) * 0.01;
            let mu = memberships(x);
            assert!((mu.iter().sum::<f64>() - 1.0).abs() < 1e-12, "x = {x}");
            assert!(mu.iter().filter(|m| **m > 0.0).count() <= 2);
        }
        assert_eq!(memberships(-7.0)[NB as usize], 1.0);
        assert_eq!(memberships(9.0)[PB as usize], 1.0);
        assert_eq!(memberships(0.0)[ZO as usize], 1.0);
        assert_eq!(memberships(-2.5)[NB as usize], 0.5);
        assert_eq!(memberships(-2.5)[NM as usize], 0.5);
    }

    #[test]
    fn table2_spot_checks_match_the_paper() {
        // Rules one to three as printed in the text.
        assert_eq!(TABLE2[NB as usize][NB as usize], [PB, NB, PS]);
        assert_eq!(TABLE2[NB as usize][NM as usize], [PB, NB, NS]);
        assert_eq!(TABLE2[NB as usize][NS as usize], [PM, NM, NB]);
        // The cell where the paper differs from the classic table (NOTES item 9).
        assert_eq!(TABLE2[NS as usize][NS as usize][0], PS);
        assert_eq!(TABLE2[PB as usize][PB as usize], [NB, PB, PB]);
    }

    #[test]
    fn single_rule_at_a_peak_gives_its_consequent_centroid() {
        let f = FuzzyTuner::paper();
        // e = ZO, ec = ZO fires one rule: ZO/ZO/NS -> ΔKd = centroid of NS = −1 (exact).
        let d = f.infer(0.0, 0.0);
        assert!(d[0].abs() < 1e-15);
        assert!(d[1].abs() < 1e-15);
        assert!((d[2] + 1.0).abs() < 1e-12, "{d:?}");
        // Edge sets are half triangles on [−3, 3]: centroid of PB alone is 3 − 1/3.
        let d = f.infer(3.0, 3.0); // NB/PB/PB
        assert!((d[0] + (3.0 - 1.0 / 3.0) * 0.1).abs() < 1e-12, "{d:?}");
        assert!((d[1] - (3.0 - 1.0 / 3.0) * 0.02).abs() < 1e-12);
        assert!((d[2] - (3.0 - 1.0 / 3.0)).abs() < 1e-12);
    }

    #[test]
    fn out_of_universe_inputs_clamp_and_nan_gives_zero() {
        let f = FuzzyTuner::paper();
        assert_eq!(f.infer(10.0, -10.0), f.infer(3.0, -3.0));
        assert_eq!(f.infer(f64::NAN, 0.0), [0.0; 3]);
        assert_eq!(f.infer(0.0, f64::INFINITY), [0.0; 3]);
    }
}
