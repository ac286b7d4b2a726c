//! The README's memory table is what `rota-sim sizes` prints for this build, so it cannot go
//! stale silently.

use std::path::Path;
use std::process::Command;

#[test]
fn the_readme_memory_table_matches_rota_sim_sizes() {
    let out = Command::new(env!("CARGO_BIN_EXE_rota-sim"))
        .arg("sizes")
        .output()
        .expect("run rota-sim sizes");
    assert!(out.status.success());
    let printed: Vec<u64> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| l.split_whitespace().next()?.parse().ok())
        .collect();
    assert_eq!(printed.len(), 5, "{printed:?}");
    let readme =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../README.md"))
            .expect("README.md");
    // The table's rows: `| what | 1 303 208 |`, between its header and the sentence after it.
    let start = readme.find("| state | bytes |").expect("the sizes table");
    let table: Vec<u64> = readme[start..]
        .lines()
        .skip(2)
        .take_while(|l| l.starts_with('|'))
        .filter_map(|l| {
            let cell = l.trim_end_matches('|').rsplit('|').next()?;
            cell.replace(' ', "").parse().ok()
        })
        .collect();
    assert_eq!(
        table, printed,
        "README.md's sizes table is stale: `rota-sim sizes` prints {printed:?}"
    );
}
