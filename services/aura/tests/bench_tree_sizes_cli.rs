//! `aura bench tree-sizes` end to end on tiny sizes: it writes the table and the raw lines.
use std::path::PathBuf;
use std::process::Command;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

#[test]
fn tree_sizes_bench_writes_table_and_raw_lines() {
    let out = std::env::temp_dir().join(format!("aura-bench-tree-sizes-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let o = Command::new(env!("CARGO_BIN_EXE_aura"))
        .current_dir(repo())
        .args(["bench", "tree-sizes", "--sizes", "10", "100", "--seeds", "1", "--planners", "sst"])
        .args(["--scenes", "config/scenes/car_two_routes.toml", "--max-seconds", "60", "--out"])
        .arg(&out)
        .output()
        .expect("aura runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let raw = std::fs::read_to_string(out.join("raw.jsonl")).unwrap();
    let lines: Vec<serde_json::Value> = raw.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 1, "one line per scene, planner and seed");
    let (line, run) = (&lines[0], &lines[0]["run"]);
    assert_eq!(
        (line["scene"].as_str(), line["planner"].as_str(), line["seed"].as_u64()),
        (Some("car_two_routes"), Some("sst"), Some(1))
    );
    assert_eq!(run["capped"], false, "200 nodes are reached well within the cap");
    assert!(run["tree_final"].as_u64().unwrap() >= 200);
    let bins = run["bins"].as_array().unwrap();
    assert_eq!(bins.iter().map(|b| b["size"].as_u64().unwrap()).collect::<Vec<_>>(), [10, 100]);
    for b in bins {
        assert!(b["iterations"].as_u64().unwrap() > 0, "{b}");
        assert!(b["mean_us"].as_f64().unwrap() > 0.0, "{b}");
    }

    let table = std::fs::read_to_string(out.join("table.md")).unwrap();
    assert!(table.contains("| µs/it at 10 | µs/it at 100 | 10 / 100 |"), "{table}");
    let row = table.lines().find(|l| l.starts_with("| car_two_routes | sst |")).expect("a row for sst");
    let cells: Vec<&str> = row.split('|').map(str::trim).filter(|c| !c.is_empty()).collect();
    // scene, planner, largest tree, capped, two sizes, one ratio, verdict
    assert_eq!(cells.len(), 8, "{row}");
    assert_eq!(cells[3], "0/1");
    for cell in &cells[4..7] {
        assert!(cell.trim_matches('*').parse::<f64>().is_ok_and(|v| v > 0.0), "not a number: {cell} in {row}");
    }
    assert!(["yes", "**no**"].contains(&cells[7]), "{row}");
    assert_eq!(String::from_utf8_lossy(&o.stdout).matches("car_two_routes | sst").count(), 1, "the table is printed");
}
