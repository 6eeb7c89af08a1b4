//! Module logs are capped with one rotated file: an external bridge that floods its stderr
//! leaves `bridge.log` and `bridge.log.1` no bigger than the cap, the run completes, and the
//! supervisor says what the cap cost (our own modules' writer: telemetry's unit tests).
use aura_tests::*;
use std::path::Path;
use std::time::Duration;

const CAP: u64 = 256 << 10;

/// `base` with `[supervision] log_cap_mib` set, and `edits`.
fn capped(tmp: &Scratch, edits: &[(&str, &str)], cap_mib: f64) -> std::path::PathBuf {
    let path = scenario("car_two_routes.toml", edits, &tmp.0);
    let text = std::fs::read_to_string(&path).expect("scenario");
    std::fs::write(&path, format!("{text}\n\n[supervision]\nlog_cap_mib = {cap_mib}\n")).expect("write");
    path
}

fn size(p: &Path) -> u64 {
    std::fs::metadata(p).map(|m| m.len()).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn a_bridge_flooding_its_stderr_leaves_a_log_no_bigger_than_the_cap() {
    let tmp = Scratch::new("bridge-flood");
    // 4 MB of 100-byte lines, then the built-in bridge.
    let script = format!(
        "yes 'flood flood flood flood flood flood flood flood flood flood flood flood flood flood flood flood flood fl' | head -n 40000 >&2; exec {} \"$@\"",
        bin_dir().join("aura-sim-bridge").display()
    );
    let bridge = format!("bridge = [\"sh\", \"-c\", {script:?}, \"sh\"]");
    let path = capped(&tmp, &[("bridge =", &bridge)], CAP as f64 / (1u64 << 20) as f64);
    let mut run = Run::start(&path, &tmp.0.join("run"));
    let status = run.wait(Duration::from_secs(180));
    let stderr = run.stderr();
    assert_eq!(status.code(), Some(0), "{stderr}");
    let logs = tmp.0.join("run/logs");
    let (now, older) = (size(&logs.join("bridge.log")), size(&logs.join("bridge.log.1")));
    assert!(now <= CAP && older <= CAP, "bridge.log {now} B, bridge.log.1 {older} B, cap {CAP} B");
    assert!(older > CAP / 2, "the rotated file holds the flood's tail: {older} B");
    let said = stderr.lines().find(|l| l.contains("bridge.log reached its cap")).unwrap_or_else(|| panic!("{stderr}"));
    assert!(said.contains("rotated") && said.contains("older lines discarded"), "{said}");
    // What the bridge said after the flood (the sim bridge's own lines) is kept.
    let text = std::fs::read_to_string(logs.join("bridge.log")).unwrap();
    assert!(!text.is_empty());
}

#[test]
fn a_log_cap_out_of_range_is_refused_by_name() {
    let tmp = Scratch::new("cap-range");
    for bad in ["0", "0.001", "1e300", "nan"] {
        let path = capped(&tmp, &[], 1.0);
        let text = std::fs::read_to_string(&path).unwrap().replace("log_cap_mib = 1", &format!("log_cap_mib = {bad}"));
        std::fs::write(&path, text).unwrap();
        let mut run = Run::start(&path, &tmp.0.join(format!("run-{bad}")));
        let status = run.wait(Duration::from_secs(30));
        assert_eq!(status.code(), Some(2), "{bad}: {}", run.stderr());
        assert!(run.stderr().contains("supervision.log_cap_mib"), "{bad}: {}", run.stderr());
    }
}
