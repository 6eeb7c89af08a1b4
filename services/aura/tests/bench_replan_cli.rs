//! `aura bench replan` end to end on a short session: it writes one CSV row per cycle and
//! the table.
use std::path::PathBuf;
use std::process::Command;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

#[test]
fn replan_bench_writes_cycles_and_table() {
    let out = std::env::temp_dir().join(format!("aura-bench-replan-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let o = Command::new(env!("CARGO_BIN_EXE_aura"))
        .current_dir(repo())
        .args(["bench", "replan", "--reroots", "20", "--offline", "2000", "--iterations", "100"])
        .args(["--scenes", "config/scenes/car_two_routes.toml", "--out"])
        .arg(&out)
        .output()
        .expect("aura runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let csv = std::fs::read_to_string(out.join("car_two_routes-sst.csv")).unwrap();
    let mut reader = csv::Reader::from_reader(csv.as_bytes());
    let header = reader.headers().unwrap().clone();
    let col = |name: &str| header.iter().position(|h| h == name).unwrap_or_else(|| panic!("no column {name}"));
    let rows: Vec<csv::StringRecord> = reader.records().map(Result::unwrap).collect();
    assert_eq!(rows.len(), 20, "one row per cycle");
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(r.len(), header.len(), "{r:?}");
        assert_eq!(&r[col("cycle")], (i + 1).to_string());
        assert_eq!(&r[col("iterations")], "100", "{r:?}");
        let rerooted: bool = r[col("rerooted")].parse().unwrap();
        let reroot_us: f64 = r[col("reroot_us")].parse().unwrap();
        assert_eq!(rerooted, reroot_us > 0.0, "{r:?}");
        assert!(r[col("search_us")].parse::<f64>().unwrap() > 0.0, "{r:?}");
        let nodes: u64 = r[col("tree_nodes")].parse().unwrap();
        let witnesses: u64 = r[col("witnesses")].parse().expect("SST has witnesses");
        assert!(nodes >= 1 && witnesses <= 3 * nodes, "{r:?}");
        assert!(r[col("rss_kb")].parse::<u64>().unwrap() > 0, "{r:?}");
    }
    assert!(rows.iter().any(|r| &r[col("rerooted")] == "true"), "the session re-roots");

    let table = std::fs::read_to_string(out.join("table.md")).unwrap();
    assert!(table.contains("| witnesses / nodes (max) | RSS kB at cycle 4 | RSS kB last | last / 4 |"), "{table}");
    let row = table.lines().find(|l| l.starts_with("| car_two_routes | sst |")).expect("a row for sst");
    let cells: Vec<&str> = row.split('|').map(str::trim).filter(|c| !c.is_empty()).collect();
    assert_eq!(cells.len(), 17, "{row}");
    assert!(cells[2].ends_with("/20"), "{row}");
    for cell in &cells[4..] {
        assert!(cell.trim_matches('*').parse::<f64>().is_ok_and(|v| v >= 0.0), "not a number: {cell} in {row}");
    }
    let max_ratio: f64 = cells[13].trim_matches('*').parse().unwrap();
    assert!(max_ratio <= 3.0, "{row}");
    assert_eq!(String::from_utf8_lossy(&o.stdout).matches("car_two_routes | sst").count(), 1, "the table is printed");
}
