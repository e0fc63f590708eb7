//! Surface segments and the delayed-command device.

use nalgebra::Vector2;
use plant_sim::contact::Surface;
use plant_sim::Plant;
use shared::scenario::{SurfaceParams, SurfaceSegment};
use shared::Scenario;

fn paper() -> Scenario {
    Scenario::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/paper.toml"
    ))
    .expect("paper")
}

#[test]
fn the_material_is_the_last_segment_started() {
    let mut p: SurfaceParams = paper().surface.clone();
    p.segments = vec![
        SurfaceSegment {
            from: -0.75,
            stiffness: 5e4,
            damping: 0.0,
        },
        SurfaceSegment {
            from: -0.72,
            stiffness: 2e3,
            damping: 1.0,
        },
    ];
    let s = Surface::new(&p);
    // t = (-1, 0): t·p = -x.
    assert_eq!(s.material(-0.80), (1e4, 10.0));
    assert_eq!(s.material(-0.75), (5e4, 0.0));
    assert_eq!(s.material(-0.73), (5e4, 0.0));
    assert_eq!(s.material(-0.70), (2e3, 1.0));
    // 1 mm deep at x = 0.74 (t·p = -0.74): the 5e4 segment, 50 N.
    let f = s.force(&Vector2::new(0.74, 0.399), &Vector2::zeros());
    assert!((f.normal - 50.0).abs() < 1e-9, "{}", f.normal);
    let f = s.force(&Vector2::new(0.80, 0.399), &Vector2::zeros());
    assert!((f.normal - 10.0).abs() < 1e-9, "{}", f.normal);
}

#[test]
fn a_delayed_device_applies_each_command_one_period_late() {
    let base = paper();
    let mut spec = base.spec().clone();
    spec.device.command_delay_periods = 1;
    let delayed = Scenario::from_spec(spec, "delayed").expect("valid");
    let mut now = Plant::new(&base);
    let mut late = Plant::new(&delayed);
    let taus: Vec<Vector2<f64>> = (0..50)
        .map(|i| Vector2::new(1.0 + 0.01 * f64::from(i), -0.5 + 0.02 * f64::from(i)))
        .collect();
    // The late plant gets zero first, then the same sequence one step behind.
    now.step(Vector2::zeros());
    for (i, tau) in taus.iter().enumerate() {
        late.step(*tau);
        if i + 1 < taus.len() {
            now.step(*tau);
        }
    }
    let (a, b) = (now.sample(), late.sample());
    // The same physics; the late plant reports its command one period older.
    let physics = |s: plant_sim::PlantSample| plant_sim::PlantSample {
        applied_tick: None,
        ..s
    };
    assert_eq!(physics(a), physics(b));
    assert_eq!((a.applied_age(), b.applied_age()), (Some(1), Some(2)));
}
