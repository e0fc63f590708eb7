use shared::scenario::ControllerKind;
use shared::Scenario;
use tools::metrics::Metrics;
#[test]
fn explore() {
    let file = std::env::var("SCN").unwrap_or("../scenarios/paper.toml".into());
    let s = Scenario::load(&file).unwrap();
    let mut spec = s.spec().clone();
    let arr = |v: &str| -> [f64; 3] { let x: Vec<f64> = v.split(',').map(|t| t.parse().unwrap()).collect(); [x[0], x[1], x[2]] };
    if let Ok(v) = std::env::var("NNF") { spec.controller.force.nn_rate = arr(&v); }
    if let Ok(v) = std::env::var("NNP") { spec.controller.position.nn_rate = arr(&v); }
    if let Ok(v) = std::env::var("FSF") { spec.controller.force.fuzzy_scale = arr(&v); }
    if let Ok(v) = std::env::var("FSP") { spec.controller.position.fuzzy_scale = arr(&v); }
    if let Ok(v) = std::env::var("GP") { let g = arr(&v); spec.controller.position.kp = g[0]; spec.controller.position.ki = g[1]; spec.controller.position.kd = g[2]; }
    if let Ok(v) = std::env::var("GPMIN") { spec.controller.position.gain_min = arr(&v); }
    if let Ok(v) = std::env::var("GPMAX") { spec.controller.position.gain_max = arr(&v); }
    if let Ok(v) = std::env::var("GF") { let g = arr(&v); spec.controller.force.kp = g[0]; spec.controller.force.ki = g[1]; spec.controller.force.kd = g[2]; }
    if let Ok(v) = std::env::var("GFMIN") { spec.controller.force.gain_min = arr(&v); }
    if let Ok(v) = std::env::var("GFMAX") { spec.controller.force.gain_max = arr(&v); }
    if let Ok(v) = std::env::var("ESP") { let g = arr(&v); spec.controller.position.e_scale = g[0]; spec.controller.position.ec_scale = g[1]; }
    if let Ok(v) = std::env::var("ESF") { let g = arr(&v); spec.controller.force.e_scale = g[0]; spec.controller.force.ec_scale = g[1]; }
    if let Ok(v) = std::env::var("K") { spec.surface.stiffness = v.parse().unwrap(); }
    if let Ok(v) = std::env::var("FREF") { spec.controller.force_setpoint = v.parse().unwrap(); }
    if let Ok(v) = std::env::var("NOISE") { spec.sensor.noise_std = v.parse().unwrap(); }
    let s = Scenario::from_spec(spec, "x").unwrap();
    for k in [ControllerKind::Pid, ControllerKind::FuzzyPid, ControllerKind::FnnPid] {
        let mut recs = Vec::new();
        tools::sim::run(&s, k, |r| recs.push(*r)).unwrap();
        let m = Metrics::compute(&recs, &s);
        println!("{k:>10}: settle {:?} fmax {:.4} tan {:.5} nor {:.5} rx {:?} ry {:?} rf {:?} fiae {:.5} tiae {:.4e}", m.force_settling_s, m.force_max_err_n.unwrap(), m.track_tan_max_err_mm.unwrap(), m.track_norm_max_err_mm.unwrap(), m.reconv_x_s, m.reconv_y_s, m.reconv_force_s, m.force_iae, m.track_iae);
        if std::env::var("BINS").is_ok() {
            let mut line = String::new();
            for b in 0..20 {
                let (mut et, mut en, mut ef) = (0.0, 0.0, 0.0);
                for r in recs.iter().filter(|r| r.t >= b as f64 * 0.5 && r.t < (b + 1) as f64 * 0.5) {
                    et += (r.x_cmd[0] - r.x[0]).abs() * 1e-3; en += (r.x_cmd[1] - r.x[1]).abs() * 1e-3; ef += (r.f_n - r.f_ref).abs() * 1e-3;
                }
                line += &format!(" [{:.1e} {:.1e} {:.2e}]", et, en, ef);
            }
            println!("{line}");
        }
        if std::env::var("DUMP").is_ok() {
            for r in recs.iter().step_by(100) {
                println!("{:.2} f={:.4} ex={:.2e} ey={:.2e} d={:.3e} g={:?} gf={:?} tau={:?}", r.t, r.f_n, r.x_cmd[0]-r.x[0], r.x_cmd[1]-r.x[1], r.x_ref[1]-r.x_cmd[1], r.gains_position, r.gains_force, r.tau);
            }
        }
    }
}
#[test]
fn probe() {
    use controller::Controller;
    use plant_sim::Plant;
    let s = Scenario::load("../scenarios/paper-disturbance.toml").unwrap();
    let mut plant = Plant::new(&s);
    let mut c = Controller::new(&s, ControllerKind::FuzzyPid).unwrap();
    for k in 0..7000u64 {
        let smp = plant.sample();
        let o = c.step(&tools::sim::observe(&smp));
        if k >= 6990 {
            let e = o.x_cmd - smp.ee;
            println!("{k} e={:?} v={:?} sat={} tau={:?} g={:?} delta={}", e, smp.ee_vel, o.saturated, o.tau, o.gains, c.force_shift());
        }
        plant.step(o.tau);
    }
}
