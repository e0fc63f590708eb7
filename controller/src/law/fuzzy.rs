//! Fuzzy gain tuner (INTERFACE STUB from the `tools` branch; the controller work
//! owns and replaces this file).

/// The fuzzy inference of the paper's Table 2.
#[derive(Debug, Clone)]
pub struct FuzzyTuner {
    _private: (),
}

impl FuzzyTuner {
    /// The tuner of the paper (Table 2, universes of section 3).
    pub fn paper() -> Self {
        todo!("controller work")
    }

    /// ΔKp, ΔKi, ΔKd for (e, ec) on the universe [−3, 3].
    pub fn infer(&self, _e: f64, _ec: f64) -> [f64; 3] {
        todo!("controller work")
    }
}
