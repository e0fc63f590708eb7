//! Lockstep stays bit-identical to `fnnpid sim`, and `fnnpid sim` stays what
//! it was, for every scenario of `scenarios/` under every law
//! (`ControllerKind::ALL`).
//!
//! Each scenario is cut to [`DURATION_S`] ([`cut`]: the line motion and the
//! disturbances that start later are moved into the window, keeping their
//! lengths, so that the cut still exercises them) and run by `fnnpid sim` and
//! by `fnnpid run --mode lockstep` (a prefix of its own per cell). A run the
//! safety envelope stops (exit 3, e.g. the fixed PID on `stiff-noisy`) is a
//! result too: lockstep must stop at the same tick. Then:
//!
//! * lockstep exits as sim does, and its deterministic files (`ticks.csv`, `scenario.toml`) equal
//!   sim's byte for byte, and its `gaps.csv` lists no gap (`telemetry.csv`,
//!   `summary.json`, `timing.*` hold wall-clock times and are not compared);
//! * the SHA-256 of sim's `ticks.csv` equals the cell's line of the committed
//!   table [`TABLE`] (`sha256sum ticks.csv` prints the same digest).
//!
//! `FNNPID_UPDATE_HASHES=1` rewrites the table from this build (refused
//! under CI); do it only for an intended change of the numerics or of
//! `ticks.csv`, and say so in the commit. The ignored test
//! [`another_build_sims_equal_this_build_and_the_table`] runs the sims of
//! another build (`FNNPID_OTHER_FNNPID=/path/to/fnnpid`) on the same cut
//! scenarios and names the first line of `ticks.csv` where they differ.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use shared::scenario::{ControllerKind, ScenarioSpec, TrajectoryKind};
use shared::Scenario;
use test_support::{
    assert_nothing_left, bin, fnnpid_run, repo_file, run, shown, under_ci, TestEnv,
};

/// Length of every cut scenario (s).
const DURATION_S: f64 = 0.5;
/// Where, as a fraction of the cut, a later line motion starts.
const MOTION_AT: f64 = 0.4;
/// Where, as a fraction of the cut, a later disturbance starts.
const DISTURBANCE_AT: f64 = 0.6;
/// The exit code of a run the safety envelope stopped (docs/CLI.md).
const ENVELOPE_STOP: i32 = 3;
/// Cells run at once (each its own sim, then its own lockstep run).
const WORKERS: usize = 3;
/// The committed table, from the repository's root.
const TABLE: &str = "tests/data/sim_hashes.toml";
/// Set to `1` to rewrite [`TABLE`] from this build.
const UPDATE_ENV: &str = "FNNPID_UPDATE_HASHES";
/// The `fnnpid` of another build, for the ignored test.
const OTHER_ENV: &str = "FNNPID_OTHER_FNNPID";
/// Where the ignored test writes that build's table (optional).
const OTHER_OUT_ENV: &str = "FNNPID_OTHER_HASHES_OUT";
const REGENERATE: &str = "cargo build --release -p fnnpid -p plant_sim -p controller -p logger \
     && FNNPID_UPDATE_HASHES=1 cargo test --release -p tests --test sim_hashes";

/// One scenario of `scenarios/` (its file stem) under one law.
struct Cell {
    scenario: String,
    law: ControllerKind,
}

impl Cell {
    fn name(&self) -> String {
        format!("{}/{}", self.scenario, self.law.name())
    }

    /// A fresh directory and prefix with the cut scenario in it; returns the
    /// env, the scenario's path and its ticks.
    fn env(&self) -> (TestEnv, PathBuf, u64) {
        let env = TestEnv::new(&format!("simhash-{}-{}", self.scenario, self.law.name()));
        let path = env.path("scenario.toml");
        let src = repo_file(&format!("scenarios/{}.toml", self.scenario));
        let ticks = cut(&src, self.law, &path);
        (env, path, ticks)
    }
}

/// Every scenario of `scenarios/` (sorted) under every law.
fn cells() -> Vec<Cell> {
    let dir = repo_file("scenarios");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("cannot list {}: {e}", dir.display()))
        .filter_map(|e| {
            let p = e.expect("directory entry").path();
            let stem = p.file_stem()?.to_str()?.to_string();
            (p.extension()? == "toml").then_some(stem)
        })
        .collect();
    names.sort();
    assert!(!names.is_empty(), "no scenario in {}", dir.display());
    let all = |scenario: String| ControllerKind::ALL.map(|law| (scenario.clone(), law));
    let cell = |(scenario, law)| Cell { scenario, law };
    names.into_iter().flat_map(all).map(cell).collect()
}

/// Writes `src` run by `law` and cut to [`DURATION_S`] to `dest`; returns its
/// ticks. A line motion starting after [`MOTION_AT`] of the cut starts there,
/// a disturbance starting after [`DISTURBANCE_AT`] there, both keeping their
/// lengths; deadline misses never stop the run (as `test_support`'s short
/// scenarios).
fn cut(src: &Path, law: ControllerKind, dest: &Path) -> u64 {
    let full = Scenario::load(src).unwrap_or_else(|e| panic!("{e}"));
    let mut spec: ScenarioSpec = (*full).clone();
    spec.timing.duration_s = DURATION_S;
    spec.controller.kind = law;
    spec.runtime.max_consecutive_misses = Some(0);
    let motion = MOTION_AT * DURATION_S;
    let t = &mut spec.trajectory;
    if t.kind == TrajectoryKind::Line && t.t_start_s > motion {
        t.t_end_s = motion + (t.t_end_s - t.t_start_s);
        t.t_start_s = motion;
    }
    let push = DISTURBANCE_AT * DURATION_S;
    for d in spec.disturbances.iter_mut().filter(|d| d.start_s > push) {
        d.end_s = d.end_s.map(|e| push + (e - d.start_s));
        d.start_s = push;
    }
    let origin = format!("{} cut to {DURATION_S} s", src.display());
    let cut = Scenario::from_spec(spec, &origin).unwrap_or_else(|e| panic!("{e}"));
    std::fs::write(dest, cut.to_toml())
        .unwrap_or_else(|e| panic!("cannot write {}: {e}", dest.display()));
    cut.ticks()
}

/// The exit code of `what` (`out`): 0, or [`ENVELOPE_STOP`]; else it fails.
fn finished(what: &str, out: &std::process::Output) -> i32 {
    let code = out.status.code();
    assert!(
        matches!(code, Some(0 | ENVELOPE_STOP)),
        "{what} failed:\n{}",
        shown(out)
    );
    code.unwrap_or_default()
}

/// Runs `fnnpid sim` (the binary `fnnpid`) on `scenario` into `out`; returns
/// its exit code ([`finished`]).
fn sim(fnnpid: &Path, scenario: &Path, out: &Path) -> i32 {
    let mut cmd = Command::new(fnnpid);
    cmd.args(["sim", "--scenario"])
        .arg(scenario)
        .arg("--out")
        .arg(out);
    let o = run("fnnpid sim", &mut cmd, Duration::from_secs(60));
    finished(&format!("{} sim", fnnpid.display()), &o)
}

fn read(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
}

/// `None` if `a` and `b` are equal, else where they first differ: the line
/// (1 is the header) and both lines.
fn first_difference(a: &[u8], b: &[u8]) -> Option<String> {
    let lines = |x: &[u8]| -> Vec<String> {
        String::from_utf8_lossy(x)
            .lines()
            .map(str::to_string)
            .collect()
    };
    let (la, lb) = (lines(a), lines(b));
    let show = |l: Option<&String>| l.map_or("<end of file>", |s| s.as_str()).to_string();
    let at = (0..la.len().max(lb.len())).find(|&i| la.get(i) != lb.get(i));
    (a != b).then(|| match at {
        Some(i) => format!(
            "line {}: `{}` vs `{}`",
            i + 1,
            show(la.get(i)),
            show(lb.get(i))
        ),
        None => "same lines, different line ends".into(),
    })
}

/// `a` and `b` are the same bytes, else a message naming `what`.
fn same_file(what: &str, a: &Path, b: &Path) -> Result<(), String> {
    match first_difference(&read(a), &read(b)) {
        None => Ok(()),
        Some(d) => Err(format!("{what}: {} vs {}: {d}", a.display(), b.display())),
    }
}

/// Sim, then lockstep, of `cell`: the SHA-256 of sim's `ticks.csv`, and the
/// ways lockstep's files differ from sim's.
fn sim_and_lockstep(cell: &Cell) -> (String, Vec<String>) {
    let (env, scenario, ticks) = cell.env();
    let (sim_dir, run_dir) = (env.path("sim"), env.path("run"));
    let sim_code = sim(&bin("fnnpid"), &scenario, &sim_dir);
    let o = run(
        "fnnpid run --mode lockstep",
        fnnpid_run("lockstep", &scenario, &run_dir, &env.prefix).arg("--no-report"),
        Duration::from_secs(120),
    );
    let code = finished(&format!("{}: fnnpid run --mode lockstep", cell.name()), &o);
    assert_nothing_left(&env.prefix);

    let ticks_csv = read(&sim_dir.join("ticks.csv"));
    let rows = ticks_csv.iter().filter(|c| **c == b'\n').count() as u64 - 1;
    let (n, stopped) = (cell.name(), sim_code == ENVELOPE_STOP);
    assert!(
        stopped == (rows < ticks),
        "{n}: sim exit {sim_code}, {rows} of {ticks} ticks"
    );
    let mut errors = Vec::new();
    if code != sim_code {
        errors.push(format!("{n}: lockstep exits {code}, sim {sim_code}"));
    }
    for file in ["ticks.csv", "scenario.toml"] {
        let what = format!("{n}: lockstep's {file} is not sim's");
        if let Err(e) = same_file(&what, &sim_dir.join(file), &run_dir.join(file)) {
            errors.push(e);
        }
    }
    let gaps = String::from_utf8_lossy(&read(&run_dir.join("gaps.csv"))).into_owned();
    // The ticks after an envelope stop were never run: the logger's one gap.
    let tail = format!("{rows},{},{}", ticks - 1, ticks - rows);
    if gaps.lines().skip(1).ne(stopped.then_some(tail.as_str())) {
        errors.push(format!("{n}: lockstep lost ticks: gaps.csv\n{gaps}"));
    }
    (sha256::hex(&ticks_csv), errors)
}

/// `f` of every cell, [`WORKERS`] at a time, in the cells' order.
fn parallel<T: Send>(cells: &[Cell], f: impl Fn(&Cell) -> T + Sync) -> Vec<T> {
    let next = AtomicUsize::new(0);
    let out: Mutex<Vec<Option<T>>> = Mutex::new(cells.iter().map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..WORKERS.min(cells.len()) {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(c) = cells.get(i) else { break };
                let r = f(c);
                out.lock().expect("results")[i] = Some(r);
            });
        }
    });
    let out = out.into_inner().expect("results");
    out.into_iter()
        .map(|r| r.expect("every cell ran"))
        .collect()
}

/// The table: scenario → law → SHA-256 of sim's `ticks.csv`.
type Table = BTreeMap<String, BTreeMap<String, String>>;

fn read_table(path: &Path) -> Table {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| {
        panic!(
            "cannot read {}: {e}; regenerate it: {REGENERATE}",
            path.display()
        )
    });
    toml::from_str(&text).unwrap_or_else(|e| panic!("{} does not parse: {e}", path.display()))
}

/// The table's text: scenarios sorted, laws in `ControllerKind::ALL` order.
fn table_text(cells: &[Cell], hashes: &[String]) -> String {
    let mut text = format!(
        "# SHA-256 of the ticks.csv `fnnpid sim` writes for each scenario of\n\
         # scenarios/ cut to {DURATION_S} s under each law (tests/tests/sim_hashes.rs).\n\
         # `sha256sum ticks.csv` prints the same. Regenerate (only for an intended\n\
         # change of the numerics or of ticks.csv):\n#   {REGENERATE}\n"
    );
    let mut last = "";
    for (c, h) in cells.iter().zip(hashes) {
        if c.scenario != last {
            text.push_str(&format!("\n[{}]\n", c.scenario));
            last = &c.scenario;
        }
        text.push_str(&format!("{} = \"{h}\"\n", c.law.name()));
    }
    text
}

/// The cells whose hash is not the table's, and the table's cells that no
/// scenario has.
fn against_table(table: &Table, cells: &[Cell], hashes: &[String], whose: &str) -> Vec<String> {
    let mut errors = Vec::new();
    for (c, h) in cells.iter().zip(hashes) {
        let want = table.get(&c.scenario).and_then(|t| t.get(c.law.name()));
        if want != Some(h) {
            let want = want.map_or("no line", |w| w.as_str());
            errors.push(format!(
                "{}: {whose} sha256 {h}, the table {want}",
                c.name()
            ));
        }
    }
    let names: Vec<String> = cells.iter().map(Cell::name).collect();
    for (s, laws) in table {
        let stale = laws.keys().map(|l| format!("{s}/{l}"));
        errors.extend(stale.filter(|n| !names.contains(n)).map(|n| n + ": stale"));
    }
    errors
}

fn update_requested() -> bool {
    std::env::var(UPDATE_ENV).is_ok_and(|v| !v.is_empty() && v != "0")
}

#[test]
fn lockstep_equals_sim_and_sim_equals_the_table() {
    let start = Instant::now();
    let cells = cells();
    let results = parallel(&cells, sim_and_lockstep);
    let (hashes, lockstep): (Vec<String>, Vec<Vec<String>>) = results.into_iter().unzip();
    let lockstep: Vec<String> = lockstep.into_iter().flatten().collect();
    let path = repo_file(TABLE);
    if update_requested() {
        assert!(!under_ci(), "{UPDATE_ENV} is refused under CI");
        std::fs::write(&path, table_text(&cells, &hashes)).expect("write the table");
    }
    let table = against_table(&read_table(&path), &cells, &hashes, "this build's");
    let secs = start.elapsed().as_secs_f64();
    eprintln!("{} cells, {WORKERS} at a time: {secs:.1} s", cells.len());
    assert!(
        lockstep.is_empty() && table.is_empty(),
        "lockstep is not sim in {} case(s):\n{}\nsim's ticks.csv is not the table's in {} \
         cell(s) of {TABLE}:\n{}\nIf that change is intended, regenerate the table: {REGENERATE}",
        lockstep.len(),
        lockstep.join("\n"),
        table.len(),
        table.join("\n")
    );
}

/// `FNNPID_OTHER_FNNPID=/work/law-target/release/fnnpid cargo test --release
/// -p tests --test sim_hashes -- --ignored`: the sims of that build equal this
/// build's and the table; `FNNPID_OTHER_HASHES_OUT=FILE` also writes that
/// build's table to FILE.
#[test]
#[ignore = "needs another build's fnnpid in FNNPID_OTHER_FNNPID"]
fn another_build_sims_equal_this_build_and_the_table() {
    let other = std::env::var_os(OTHER_ENV)
        .map(PathBuf::from)
        .unwrap_or_else(|| panic!("set {OTHER_ENV} to the fnnpid of the other build"));
    assert!(other.is_file(), "{OTHER_ENV}: no file {}", other.display());
    let cells = cells();
    let results = parallel(&cells, |cell| {
        let (env, scenario, _) = cell.env();
        let (ours, theirs) = (env.path("this"), env.path("other"));
        sim(&bin("fnnpid"), &scenario, &ours);
        sim(&other, &scenario, &theirs);
        let what = format!("{}: ticks.csv of this build vs the other", cell.name());
        let diff = same_file(&what, &ours.join("ticks.csv"), &theirs.join("ticks.csv"));
        (sha256::hex(&read(&theirs.join("ticks.csv"))), diff.err())
    });
    let (hashes, diffs): (Vec<String>, Vec<Option<String>>) = results.into_iter().unzip();
    if let Some(out) = std::env::var_os(OTHER_OUT_ENV) {
        std::fs::write(&out, table_text(&cells, &hashes)).expect("write the other table");
    }
    let diffs: Vec<String> = diffs.into_iter().flatten().collect();
    let table = read_table(&repo_file(TABLE));
    let table = against_table(&table, &cells, &hashes, "the other build's");
    assert!(
        diffs.is_empty() && table.is_empty(),
        "{}\n{}",
        diffs.join("\n"),
        table.join("\n")
    );
}

/// SHA-256 by the `sha2` crate, as `sha256sum` prints it (lowercase hex).
mod sha256 {
    use sha2::{Digest, Sha256};

    pub fn hex(bytes: &[u8]) -> String {
        Sha256::digest(bytes)
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect()
    }

    #[test]
    fn digests_are_sha256sums() {
        assert_eq!(
            hex(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }
}
