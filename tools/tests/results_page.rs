//! `docs/RESULTS.md` is in step with the code: the page is regenerated (with
//! the envelope sweep reduced to its 1 kHz cells and the 10 kHz ends, so the
//! test stays short) and every line it has must appear, in the same order, in
//! the committed page. A change to a law, a metric or a scenario that moves
//! any figure makes this fail until `fnnpid results` is run again.

use std::path::Path;

use tools::results::{generate_with, Inputs};

#[test]
fn committed_results_page_matches_a_regenerated_one() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    std::env::set_current_dir(&root).expect("workspace root");
    let page = generate_with(
        &Inputs {
            paper: "scenarios/paper.toml".into(),
            disturbance: "scenarios/paper-disturbance.toml".into(),
            threads: 2,
        },
        false,
    )
    .expect("results");
    let mut files = vec![("RESULTS.md", page.markdown.as_str())];
    files.extend(page.files.iter().map(|(n, t)| (*n, t.as_str())));
    assert_eq!(files.len(), 3, "the page and its two cell tables");
    for (name, text) in files {
        let path = Path::new("docs").join(name);
        let committed =
            std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        in_order(&path, &committed, text);
    }
}

/// Every line of `regenerated` stands in `committed`, in the same order.
fn in_order(path: &Path, committed: &str, regenerated: &str) {
    let mut lines = committed.lines();
    for (n, want) in regenerated.lines().enumerate() {
        assert!(
            lines.any(|l| l == want),
            "{} is stale: line {} of the regenerated file is not in it (in order):\n{want}\n\
             regenerate it with `cargo run --release -p fnnpid -- results`",
            path.display(),
            n + 1
        );
    }
}
