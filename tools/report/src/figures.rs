//! The paper's Figures 7-12 from run folders: one PNG each, runs overlaid.
//!
//! | file | paper | content |
//! | --- | --- | --- |
//! | `fig07_force.png` | Fig. 7 | measured normal force f_n(t) and set-point, ±5 % band |
//! | `fig08_force_error.png` | Fig. 8 | f_n − f_ref over the steady interval t ≥ 1.5 s |
//! | `fig09_tracking.png` | Fig. 9 | x(t), y(t) of the end-effector and the nominal reference |
//! | `fig10_tracking_error.png` | Fig. 10 | tangential and normal tracking error (mm), t ≥ 0.8 s |
//! | `fig11_disturbance_xy.png` | Fig. 11 | x and y error (mm) around the disturbance step |
//! | `fig12_disturbance_force.png` | Fig. 12 | force around the disturbance step |
//!
//! Tangential error is `(p − p_ref)·t̂` against the nominal reference, normal
//! error `(p − p_cmd)·n̂` against the force-adjusted reference, with n̂ the
//! surface's unit normal and t̂ = (−n̂_y, n̂_x); the same split as the metrics.

use std::path::{Path, PathBuf};

use super::chart::{self, controller_color, Guide, Line, Panel, Stroke, REFERENCE};
use super::{LoadedRun, ReportError};
use runfolder::record::TickRecord;

/// Start of the steady interval of Figure 8 (s), as in the paper.
pub const STEADY_FROM_S: f64 = 1.5;
/// Start of the tracking-error window of Figure 10 (s), as in the paper.
pub const TRACK_FROM_S: f64 = 0.8;
/// The paper's max steady force error (N), drawn as a guide.
pub const PAPER_FORCE_ERR_N: f64 = 0.22;
/// The paper's max tracking error (mm), drawn as a guide.
pub const PAPER_TRACK_ERR_MM: f64 = 0.03;
/// Seconds shown before and after the disturbance onset in Figures 11-12.
pub const DISTURBANCE_WINDOW_S: (f64, f64) = (0.25, 1.5);

fn series(
    runs: &[&LoadedRun],
    keep: impl Fn(&LoadedRun, &TickRecord) -> bool,
    y: impl Fn(&LoadedRun, &TickRecord) -> f64,
) -> Vec<Line> {
    runs.iter()
        .enumerate()
        .map(|(i, r)| Line {
            label: r.label.clone(),
            points: r
                .ticks
                .iter()
                .filter(|k| keep(r, k))
                .map(|k| (k.t, y(r, k)))
                .collect(),
            color: controller_color(r.controller(), i),
            stroke: Stroke::Solid,
        })
        .collect()
}

fn reference(
    run: &LoadedRun,
    label: &str,
    keep: impl Fn(&TickRecord) -> bool,
    y: impl Fn(&TickRecord) -> f64,
) -> Line {
    Line {
        label: label.to_string(),
        points: run
            .ticks
            .iter()
            .filter(|k| keep(k))
            .map(|k| (k.t, y(k)))
            .collect(),
        color: REFERENCE,
        stroke: Stroke::Dashed,
    }
}

/// Surface frame of a run: (unit normal, unit tangent).
fn frame(run: &LoadedRun) -> ([f64; 2], [f64; 2]) {
    let n = run.scenario.surface.unit_normal();
    (n, [-n[1], n[0]])
}

/// Tangential error (mm) against the nominal reference.
pub fn tangential_err_mm(k: &TickRecord, t_hat: [f64; 2]) -> f64 {
    1e3 * ((k.x[0] - k.x_ref[0]) * t_hat[0] + (k.x[1] - k.x_ref[1]) * t_hat[1])
}

/// Normal error (mm) against the force-adjusted reference.
pub fn normal_err_mm(k: &TickRecord, n_hat: [f64; 2]) -> f64 {
    1e3 * ((k.x[0] - k.x_cmd[0]) * n_hat[0] + (k.x[1] - k.x_cmd[1]) * n_hat[1])
}

fn setpoint(run: &LoadedRun) -> f64 {
    run.ticks.last().map_or(0.0, |k| k.f_ref)
}

/// A panel of `lines` over time t (s), titled `title`, its y axis labelled
/// `y_label`; no guides, no markers.
fn over_time(title: impl Into<String>, y_label: &str, lines: Vec<Line>) -> Panel {
    Panel {
        title: title.into(),
        x_label: "time t (s)".into(),
        y_label: y_label.into(),
        lines,
        ..Panel::default()
    }
}

/// Two guides, a band from `lo` to `hi`; the upper one carries the label.
fn band(label: String, lo: f64, hi: f64) -> Vec<Guide> {
    vec![
        Guide { label, y: hi },
        Guide {
            label: String::new(),
            y: lo,
        },
    ]
}

/// The figures of a report: the folder they go into and the files written.
pub struct Figures<'a> {
    out: &'a Path,
    /// The PNG files written so far, in order.
    pub written: Vec<PathBuf>,
}

impl<'a> Figures<'a> {
    /// Figures to be written into `out`.
    pub fn new(out: &'a Path) -> Self {
        Self {
            out,
            written: Vec::new(),
        }
    }

    /// Draws `file` (a PNG in the folder) and notes it as written.
    fn draw(&mut self, file: &str, title: &str, panels: &[Panel]) -> Result<(), ReportError> {
        let path = self.out.join(file);
        chart::draw(&path, title, panels)?;
        self.written.push(path);
        Ok(())
    }

    /// Figures 7-10 of `runs` (nothing for none).
    pub fn steady(&mut self, runs: &[&LoadedRun]) -> Result<(), ReportError> {
        let Some(first) = runs.first() else {
            return Ok(());
        };
        let all = |_: &LoadedRun, _: &TickRecord| true;
        let f_set = setpoint(first);

        let mut force = series(runs, all, |_, k| k.f_n);
        force.push(reference(first, "set-point f_ref", |_| true, |k| k.f_ref));
        self.draw(
            "fig07_force.png",
            "Figure 7 — contact force response",
            &[Panel {
                guides: band("set-point ±5 %".into(), 0.95 * f_set, 1.05 * f_set),
                ..over_time("measured normal force", "normal force f_n (N)", force)
            }],
        )?;

        let steady = |_: &LoadedRun, k: &TickRecord| k.t >= STEADY_FROM_S;
        self.draw(
            "fig08_force_error.png",
            "Figure 8 — steady-state force error",
            &[Panel {
                guides: band(
                    format!("paper max ±{PAPER_FORCE_ERR_N} N"),
                    -PAPER_FORCE_ERR_N,
                    PAPER_FORCE_ERR_N,
                ),
                ..over_time(
                    format!("f_n − f_ref for t ≥ {STEADY_FROM_S} s"),
                    "force error (N)",
                    series(runs, steady, |_, k| k.f_n - k.f_ref),
                )
            }],
        )?;

        // Coordinate `i` of the end-effector, named `name`, and its reference.
        let position = |i: usize, name: &str| {
            let mut lines = series(runs, all, |_, k| k.x[i]);
            lines.push(reference(
                first,
                &format!("reference {name}_ref"),
                |_| true,
                |k| k.x_ref[i],
            ));
            over_time(format!("{name} position"), &format!("{name} (m)"), lines)
        };
        self.draw(
            "fig09_tracking.png",
            "Figure 9 — end-effector trajectory tracking",
            &[position(0, "x"), position(1, "y")],
        )?;

        let after = |_: &LoadedRun, k: &TickRecord| k.t >= TRACK_FROM_S;
        let paper_band = || {
            band(
                format!("paper max ±{PAPER_TRACK_ERR_MM} mm"),
                -PAPER_TRACK_ERR_MM,
                PAPER_TRACK_ERR_MM,
            )
        };
        self.draw(
            "fig10_tracking_error.png",
            "Figure 10 — tracking error",
            &[
                Panel {
                    guides: paper_band(),
                    ..over_time(
                        format!("tangential error (along the surface, vs. nominal reference), t ≥ {TRACK_FROM_S} s"),
                        "tangential error (mm)",
                        series(runs, after, |r, k| tangential_err_mm(k, frame(r).1)),
                    )
                },
                Panel {
                    guides: paper_band(),
                    ..over_time(
                        format!("normal error (vs. force-adjusted reference), t ≥ {TRACK_FROM_S} s"),
                        "normal error (mm)",
                        series(runs, after, |r, k| normal_err_mm(k, frame(r).0)),
                    )
                },
            ],
        )?;
        Ok(())
    }

    /// Figures 11-12 of `runs`, the runs with a disturbance (nothing for none).
    pub fn disturbance(&mut self, runs: &[&LoadedRun]) -> Result<(), ReportError> {
        let Some(first) = runs.first() else {
            return Ok(());
        };
        let t_d = first.disturbance_start().unwrap_or(0.0);
        let (before, after) = DISTURBANCE_WINDOW_S;
        let window = move |_: &LoadedRun, k: &TickRecord| k.t >= t_d - before && k.t <= t_d + after;
        let marker = vec![(t_d, format!("disturbance at {t_d} s"))];

        // The error of coordinate `i`, named `name`, against x_cmd.
        let error = |i: usize, name: &str| Panel {
            markers: marker.clone(),
            ..over_time(
                format!("{name} error ({name} − {name}_cmd)"),
                &format!("{name} error (mm)"),
                series(runs, window, |_, k| 1e3 * (k.x[i] - k.x_cmd[i])),
            )
        };
        self.draw(
            "fig11_disturbance_xy.png",
            "Figure 11 — position response to the step disturbance",
            &[error(0, "x"), error(1, "y")],
        )?;

        let mut force = series(runs, window, |_, k| k.f_n);
        force.push(reference(
            first,
            "set-point f_ref",
            |k| window(first, k),
            |k| k.f_ref,
        ));
        self.draw(
            "fig12_disturbance_force.png",
            "Figure 12 — force response to the step disturbance",
            &[Panel {
                markers: marker,
                ..over_time("measured normal force", "normal force f_n (N)", force)
            }],
        )?;
        Ok(())
    }
}
