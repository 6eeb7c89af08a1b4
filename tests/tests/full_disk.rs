//! A run directory that fills up mid-run: the run ends by name (exit 7), the group is
//! stopped cleanly, and what was written before stays on disk. The small disk is a 64 KiB
//! tmpfs mounted in a private user and mount namespace (`unshare -rm`: no root needed).
use aura_tests::*;
use std::process::{Command, Stdio};

#[test]
fn a_run_directory_that_fills_up_ends_the_run_by_name_and_keeps_what_was_written() {
    build_services();
    let tmp = Scratch::new("full-disk");
    // Several laps: far more records than fit.
    let path = scenario("car_two_routes.toml", &[("max_cycles", "max_cycles = 600\nlaps = 8")], &tmp.0);
    let disk = tmp.0.join("disk");
    std::fs::create_dir(&disk).unwrap();
    // The mount lives only as long as the namespace: the script copies the run out.
    let script = format!(
        "mount -t tmpfs -o size=64k aura-test '{disk}' || exit 99\n\
         timeout 240 '{sup}' '{scenario}' --out '{disk}/run' 2>'{tmp}/stderr'\n\
         echo $? >'{tmp}/code'\n\
         cp -r '{disk}/run' '{tmp}/copy'",
        disk = disk.display(),
        sup = bin_dir().join("aura-supervisor").display(),
        scenario = path.display(),
        tmp = tmp.0.display(),
    );
    let status = Command::new("unshare").args(["-rm", "bash", "-c", &script]).stdin(Stdio::null()).status();
    if !status.as_ref().is_ok_and(|s| s.code() != Some(99)) {
        let why = format!("no private tmpfs (unshare -rm, mount): {status:?}");
        assert!(std::env::var_os("CI").is_none(), "{why}");
        eprintln!("skipped: {why}");
        return;
    }
    let err = std::fs::read_to_string(tmp.0.join("stderr")).unwrap_or_default();
    let code = std::fs::read_to_string(tmp.0.join("code")).unwrap_or_default();
    assert_eq!(code.trim(), "7", "{err}");
    assert!(err.contains("cannot record the run: appending to the records in"), "{err}");
    assert!(err.contains("No space left on device"), "the system's reason is named: {err}");
    assert!(!err.contains("panicked"), "{err}");
    // What was appended before the disk filled is there, in whole rows.
    let copy = tmp.0.join("copy");
    let rows = trajectory_rows(&std::fs::read_to_string(copy.join("trajectory.csv")).expect("trajectory.csv"));
    assert!(!rows.is_empty(), "{err}");
    // Every file is whole or absent: no empty summary, no temporary left.
    if let Ok(text) = std::fs::read_to_string(copy.join("summary.json")) {
        assert!(serde_json::from_str::<serde_json::Value>(&text).is_ok(), "a torn summary.json: {text:?}");
    }
    let names: Vec<String> =
        std::fs::read_dir(&copy).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert!(!names.iter().any(|n| n.ends_with(".tmp")), "{names:?}");
    for log in std::fs::read_dir(copy.join("logs")).expect("logs") {
        let text = std::fs::read_to_string(log.unwrap().path()).unwrap_or_default();
        assert!(!text.contains("panicked"), "{text}");
    }
    // Stopped by the supervisor, not crashed: every module ended on the stop order.
    for module in ["executor", "synchroniser"] {
        let log = std::fs::read_to_string(copy.join(format!("logs/{module}.log"))).unwrap_or_default();
        assert!(!log.contains("ERROR"), "{module}: {log}");
    }
}
