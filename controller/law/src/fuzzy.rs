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
//! the output universe [−3, 3] (shoulders do not extend it), computed exactly
//! in closed form (see [`centroid`]). A non-finite input gives a zero
//! correction.
//!
//! Cost: an input activates at most two adjacent sets, so at most four rules
//! fire; [`FuzzyTuner::infer`] evaluates only those four (their clip levels
//! are the same numbers the full 49-rule min/max gives, bit for bit) and the
//! centroid is a fixed sum over the seven clip levels of each output: no
//! sorting, no sampling, no branches on the data. The straightforward
//! version (all 49 rules, breakpoint enumeration per unit interval) is kept
//! as the reference in `controller/tests/fuzzy_fast_vs_reference.rs`.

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
#[rustfmt::skip]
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
    let (k, lo, hi) = active_pair(x);
    mu[k] = lo;
    mu[k + 1] = hi;
    mu
}

/// The (at most) two active sets of `x`: index k of the lower one and the
/// memberships (μ_k, μ_{k+1}) = (1 − s, s); k ∈ 0 ..= 5. For a finite `x`.
#[inline]
fn active_pair(x: f64) -> (usize, f64, f64) {
    let u = x.clamp(-UNIVERSE, UNIVERSE) + UNIVERSE; // 0 ..= 6
    let k = (u.floor() as usize).min(5);
    let s = u - k as f64; // 0 ..= 1
    (k, 1.0 - s, s)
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

    /// Clip levels of the seven output sets of each output (0 = ΔKp,
    /// 1 = ΔKi, 2 = ΔKd) for inputs on [−3, 3]: Mamdani min for "and", max
    /// over the rules that share a consequent.
    ///
    /// Only the four rules of the active input pairs are evaluated: every
    /// other rule has strength 0, and `max(λ, 0) = λ` for λ >= 0, so the
    /// result is exactly that of scanning all 49 rules.
    #[inline]
    pub fn clip_levels(&self, e: f64, ec: f64) -> [[f64; 7]; 3] {
        let (i, a0, a1) = active_pair(e);
        let (j, b0, b1) = active_pair(ec);
        let mut lambda = [[0.0f64; 7]; 3];
        for (di, a) in [(0, a0), (1, a1)] {
            for (dj, b) in [(0, b0), (1, b1)] {
                let w = a.min(b);
                let rule = &self.rules[i + di][j + dj];
                for (l, &t) in lambda.iter_mut().zip(rule) {
                    let t = usize::from(t);
                    l[t] = l[t].max(w);
                }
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
        let lambda = self.clip_levels(e, ec);
        let mut out = [0.0; 3];
        for (o, v) in out.iter_mut().enumerate() {
            *v = centroid(&lambda[o]) * self.ranges[o] / UNIVERSE;
        }
        out
    }
}

/// Exact centre of gravity on [−3, 3] of `max_k min(λ_k, T_k(z))`, where T_k
/// is the triangle peaking at p_k = k − 3. Zero if every λ is zero. Each λ
/// must lie in [0, 1] (clip levels always do).
///
/// Closed form. On the unit interval between peaks k and k + 1 (s = z − p_k)
/// the aggregate is `max(g, h)` with `g = min(λ_k, 1 − s)`,
/// `h = min(λ_{k+1}, s)`, and `max(g, h) = g + h − min(g, h)`, where
/// `min(g, h) = min(m, s, 1 − s)` with `m = min(λ_k, λ_{k+1})`. Integrating
/// each term:
///
/// * a half triangle clipped at λ has area `A(λ) = λ − λ²/2` and first
///   moment `±M(λ)`, `M(λ) = λ/2 − λ²/2 + λ³/6`, about its peak (+ on the
///   right half, − on the left);
/// * the overlap `min(m, s, 1 − s)` has area `O(m) = m' − m'²`,
///   `m' = min(m, 1/2)`, centred on p_k + 1/2.
///
/// An interior set contributes two halves (area 2A, moment 2A·p_k, the ±M
/// cancel); NB only its right half, PB only its left half.
#[inline]
pub fn centroid(lambda: &[f64; 7]) -> f64 {
    let half_area = |l: f64| l - 0.5 * l * l;
    let half_moment = |l: f64| l * (0.5 - 0.5 * l + l * l / 6.0);
    let mut area = 0.0;
    let mut moment = 0.0;
    for (k, &l) in lambda.iter().enumerate() {
        let halves = if k == 0 || k == 6 { 1.0 } else { 2.0 };
        let a = halves * half_area(l);
        area += a;
        moment += a * (k as f64 - UNIVERSE);
    }
    moment += half_moment(lambda[0]) - half_moment(lambda[6]);
    for k in 0..6 {
        let m = lambda[k].min(lambda[k + 1]).min(0.5);
        let o = m - m * m;
        area -= o;
        moment -= o * (k as f64 - UNIVERSE + 0.5);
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
        // The cell where the paper differs from the classic table.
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
