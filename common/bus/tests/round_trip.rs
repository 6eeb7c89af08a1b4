//! One process, two ports: messages go through, the group's files are user-only and are
//! all gone after clean-up.
use aura_bus::names;
use aura_bus::*;
use std::os::unix::fs::PermissionsExt;

fn group(tag: u64) -> Group {
    // A prefix per test process and test, so parallel runs never meet.
    Group::for_run((std::process::id() as u64) << 16 | tag)
}

#[test]
fn fixed_and_slice_messages_round_trip_and_leave_nothing_behind() {
    let g = group(1);
    g.create_root().unwrap();
    {
        let bus = Bus::join(&g, Module::Executor, 42).unwrap();
        g.restrict_permissions().unwrap();
        let rx = bus.inbox::<PlantState>(&names::PLANT_STATE).unwrap();
        let tx = bus.outbox::<PlantState>(&names::PLANT_STATE).unwrap();
        let state = Vector::from_slice(&[1.0, 2.0, 3.0]);
        tx.send(PlantState { header: bus.header(7), state }).unwrap();
        let got = rx.receive().unwrap().expect("a message");
        assert_eq!(got.header.cycle, 7);
        assert!(got.header.check(42).is_ok());
        assert!(got.header.check(43).is_err());
        assert_eq!(got.state, state);
        assert!(rx.receive().unwrap().is_none());

        let prx = bus.slice_inbox::<PlanSetHeader, PlanEntry>(&names::PLAN_SET).unwrap();
        let ptx = bus.slice_outbox::<PlanSetHeader, PlanEntry>(&names::PLAN_SET, 4).unwrap();
        let entry = |i: u32| PlanEntry {
            plan: 0,
            role: ROLE_PATH,
            cost: 2.5,
            state: Vector::from_slice(&[i as f64]),
            control: Vector::default(),
            node: u64::from(i),
        };
        let records: Vec<PlanEntry> = (0..6).map(entry).collect();
        let header = PlanSetHeader { header: bus.header(3), plans: 1, ..Default::default() };
        assert_eq!(ptx.send(header, &records).unwrap(), 4, "cut to the configured size");
        let s = prx.receive().unwrap().expect("a plan set");
        assert_eq!(s.user_header().header.cycle, 3);
        assert_eq!(s.payload(), &records[..4]);
        drop(s);

        let files = g.shm_files();
        assert!(!files.is_empty(), "the group has shared memory");
        for f in files {
            let mode = std::fs::metadata(&f).unwrap().permissions().mode() & 0o777;
            assert_eq!(mode & 0o077, 0, "{} is {mode:o}: readable by others", f.display());
        }
        let root_mode = std::fs::metadata(&g.root).unwrap().permissions().mode() & 0o777;
        assert_eq!(root_mode, 0o700);
    }
    g.remove_leftovers();
    assert!(g.shm_files().is_empty());
    assert!(!g.root.exists());
}

#[test]
fn a_stale_group_is_swept_and_a_young_one_is_not() {
    let stale = group(2);
    let young = group(3);
    for g in [&stale, &young] {
        g.create_root().unwrap();
        drop(Bus::join(g, Module::Replanner, 1).unwrap());
        assert!(!g.shm_files().is_empty(), "a group leaves its management segment");
    }
    let hour_ago = std::time::SystemTime::now() - std::time::Duration::from_secs(3600);
    std::fs::File::open(&stale.root).unwrap().set_modified(hour_ago).unwrap();
    let swept = Group::sweep_stale(std::time::Duration::from_secs(600));
    assert!(swept.contains(&stale), "{swept:?}");
    assert!(!swept.contains(&young));
    assert!(stale.shm_files().is_empty() && !stale.root.exists());
    assert!(young.root.exists());
    young.remove_leftovers();
}
