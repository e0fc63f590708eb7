use shared::scenario::ControllerKind;
use shared::Scenario;
use tools::metrics::Metrics;
#[test]
fn explore() {
    let file = std::env::var("SCN").unwrap_or("../scenarios/paper.toml".into());
    let s = Scenario::load(&file).unwrap();
    for k in [ControllerKind::Pid, ControllerKind::FuzzyPid, ControllerKind::FnnPid] {
        let mut recs = Vec::new();
        tools::sim::run(&s, k, |r| recs.push(*r)).unwrap();
        let m = Metrics::compute(&recs, &s);
        println!("{k:>10}: {}", serde_json::to_string(&m).unwrap());
        if std::env::var("DUMP").is_ok() {
            for r in recs.iter().step_by(100) {
                println!("{:.2} f={:.4} ex={:.2e} ey={:.2e} d={:.3e} g={:?} gf={:?} tau={:?}", r.t, r.f_n, r.x_cmd[0]-r.x[0], r.x_cmd[1]-r.x[1], r.x_ref[1]-r.x_cmd[1], r.gains_position, r.gains_force, r.tau);
            }
        }
    }
}
