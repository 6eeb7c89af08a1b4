//! The message tables of docs/runtime.md (section Messages) and docs/bridges.md (Joining the
//! group, Messages) against the code:
//! 1. each layout table ("type (type name …) | fields") documents exactly the types a bridge
//!    mirrors, each with its `#[type_name]`, its size and every field at its offset
//!    (`size_of`, `offset_of!`), and the constants it names (`BUS_VERSION`, `MAX_DIM`, the
//!    modes, the stop kind, the sender of a bridge, the report kinds) with their values;
//!    every "`version = N`" in the guide is `BUS_VERSION`;
//! 2. docs/runtime.md's service table lists every service of `aura_bus::names::ALL` once, with
//!    the payload the runtime's ports use (read from the typed `inbox::<…>(&names::X)` /
//!    `outbox` / `slice_inbox` / `slice_outbox` calls in common/runtime/src), and no other;
//!    the guide's service table gives the bridge's services with those payloads and the
//!    settings of names.rs (buffer, history, max publishers, max subscribers).
use aura_bus::iceoryx2::prelude::ZeroCopySend;
use aura_bus::*;
use aura_tests::repo;
use std::collections::{BTreeMap, BTreeSet};
use std::mem::{offset_of, size_of};
use std::path::Path;

/// A Rust type as a mirror must reproduce it.
#[derive(Debug)]
struct Layout {
    name: &'static str,
    type_name: &'static str,
    size: usize,
    fields: Vec<(&'static str, usize)>,
}

macro_rules! layout {
    ($t:ty { $($f:ident),* }) => {
        Layout {
            name: stringify!($t),
            // SAFETY: type_name only returns the string given in #[type_name].
            type_name: unsafe { <$t as ZeroCopySend>::type_name() },
            size: size_of::<$t>(),
            fields: vec![$((stringify!($f), offset_of!($t, $f))),*],
        }
    };
}

/// Every type a bridge mirrors (what it receives, sends, and their parts).
#[allow(unsafe_code)]
fn bridge_layouts() -> Vec<Layout> {
    vec![
        layout!(Header { version, sender, run_id, cycle, stamp_ns }),
        layout!(Vector { dim, _pad, v }),
        layout!(Actuation { header, mode, _pad, control, duration_s, end_ns }),
        layout!(PlantState { header, state }),
        layout!(Heartbeat { header, pid, _pad }),
        layout!(RunControl { header, kind, _pad }),
        layout!(Report {
            header,
            unit,
            what,
            start_ns,
            end_ns,
            budget,
            done,
            flags,
            replan,
            reroot_ns,
            search_ns,
            tree_nodes
        }),
    ]
}

/// Values a field's documentation must state, as "VALUE word" (e.g. "2 safe hold").
fn stated_values() -> Vec<(&'static str, &'static str, Vec<String>)> {
    let v = |pairs: &[(u32, &str)]| pairs.iter().map(|(n, w)| format!("{n} {w}")).collect::<Vec<_>>();
    vec![
        ("Header", "version", vec![format!("`BUS_VERSION`, {BUS_VERSION}")]),
        ("Vector", "v", vec![format!("[f64; {MAX_DIM}]")]),
        ("Actuation", "mode", v(&[(MODE_APPLY, "apply"), (MODE_HOLD, "hold"), (MODE_SAFE_HOLD, "safe hold")])),
        ("RunControl", "kind", v(&[(CONTROL_STOP, "stop")])),
        ("Report", "unit", v(&[(UNIT_NANOSECONDS, "ns")])),
        ("Report", "what", v(&[(WHAT_WORK, "work"), (HOP_ACTUATION, "actuation hop"), (WHAT_REFUSED, "refused")])),
    ]
}

fn read(doc: &str) -> String {
    std::fs::read_to_string(repo().join(doc)).unwrap_or_else(|e| panic!("{doc}: {e}"))
}

/// The body rows (cells, trimmed) of the table whose header row starts with `header`.
fn table(doc: &str, text: &str, header: &str) -> Vec<Vec<String>> {
    let mut lines = text.lines().skip_while(|l| !l.starts_with(header));
    assert!(lines.next().is_some(), "{doc}: no table with the header `{header}`");
    assert!(lines.next().is_some_and(|l| l.starts_with("|---")), "{doc}: `{header}` has no separator row");
    lines
        .take_while(|l| l.starts_with('|'))
        .map(|l| l.trim().trim_matches('|').split('|').map(|c| c.trim().to_string()).collect())
        .collect()
}

/// The `code spans` of a cell, in order.
fn spans(cell: &str) -> Vec<&str> {
    cell.split('`').skip(1).step_by(2).collect()
}

/// Splits at the commas outside parentheses and code spans.
fn items(cell: &str) -> Vec<String> {
    let (mut out, mut cur, mut depth, mut code) = (Vec::new(), String::new(), 0i32, false);
    for c in cell.chars() {
        match c {
            '`' => code = !code,
            '(' | '[' if !code => depth += 1,
            ')' | ']' if !code => depth -= 1,
            ',' if !code && depth == 0 => {
                out.push(std::mem::take(&mut cur).trim().to_string());
                continue;
            }
            _ => {}
        }
        cur.push(c);
    }
    out.push(cur.trim().to_string());
    out
}

/// One documented field: "OFFSET `name: type` (note)", "OFFSET header" or "OFFSET pad".
fn field(doc: &str, ty: &str, item: &str) -> (String, usize) {
    let digits: String = item.chars().take_while(char::is_ascii_digit).collect();
    let offset = digits.parse().unwrap_or_else(|_| panic!("{doc}: {ty}: `{item}` does not start with an offset"));
    let rest = item[digits.len()..].trim();
    let name = if let Some(code) = rest.strip_prefix('`') {
        code.split(['`', ':']).next().unwrap_or_default().trim().to_string()
    } else {
        match rest.split_whitespace().next() {
            Some("pad") => "_pad".to_string(),
            Some(word) => word.to_string(),
            None => panic!("{doc}: {ty}: `{item}` names no field"),
        }
    };
    (name, offset)
}

/// Checks a layout table against the Rust types.
fn check_layouts(doc: &str, header: &str) {
    let text = read(doc);
    let rust = bridge_layouts();
    let mut seen = BTreeSet::new();
    for row in table(doc, &text, header) {
        let head = spans(&row[0]);
        let (name, type_name) = (head[0], head.get(1).copied().unwrap_or_default());
        let want = rust.iter().find(|l| l.name == name).unwrap_or_else(|| {
            panic!("{doc}: the layout table documents `{name}`, which is not a type a bridge mirrors")
        });
        assert!(seen.insert(name.to_string()), "{doc}: `{name}` twice");
        assert_eq!(type_name, want.type_name, "{doc}: {name}'s type name");
        let size: String = row[0].rsplit(',').next().unwrap_or_default().chars().filter(char::is_ascii_digit).collect();
        assert_eq!(size.parse::<usize>().ok(), Some(want.size), "{doc}: {name}'s size ({})", row[0]);
        let fields: Vec<(String, usize, String)> = items(&row[1])
            .into_iter()
            .map(|item| {
                let (f, o) = field(doc, name, &item);
                (f, o, item)
            })
            .collect();
        let documented: Vec<(&str, usize)> = fields.iter().map(|(f, o, _)| (f.as_str(), *o)).collect();
        assert_eq!(documented, want.fields, "{doc}: {name}'s fields (name, offset), in order: docs (left) vs Rust");
        for (ty, f, values) in stated_values().into_iter().filter(|(ty, ..)| *ty == name) {
            let item = &fields.iter().find(|(n, ..)| n == f).expect("a documented field").2;
            for v in values {
                assert!(item.contains(&v), "{doc}: {ty}.{f} must say `{v}`: `{item}`");
            }
        }
    }
    let all: BTreeSet<String> = rust.iter().map(|l| l.name.to_string()).collect();
    assert_eq!(seen, all, "{doc}: the layout table must document every type a bridge mirrors");
    let sender = format!("bridge = {}", Module::Bridge as u32);
    let sender_alt = format!("bridge {}", Module::Bridge as u32);
    let header_row = text.lines().find(|l| l.starts_with("| `Header`")).expect("the Header row");
    assert!(header_row.contains(&sender) || header_row.contains(&sender_alt), "{doc}: a bridge's sender: {header_row}");
    for (i, _) in text.match_indices("`version = ") {
        let n: String = text[i + 11..].chars().take_while(char::is_ascii_digit).collect();
        assert_eq!(n.parse::<u32>().ok(), Some(BUS_VERSION), "{doc}: `version = {n}` is not BUS_VERSION");
    }
}

#[test]
fn the_runtime_layout_table_is_the_rust_types() {
    check_layouts("docs/runtime.md", "| type (type name");
}

#[test]
fn the_guides_layout_table_is_the_rust_types() {
    check_layouts("docs/bridges.md", "| type (type name");
}

/// Every `.rs` file under `dir`.
fn sources(dir: &Path, out: &mut Vec<(String, String)>) {
    for entry in std::fs::read_dir(dir).expect("a source directory").flatten() {
        let path = entry.path();
        if path.is_dir() {
            sources(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push((path.display().to_string(), std::fs::read_to_string(&path).expect("a source file")));
        }
    }
}

/// service constant (`PLAN_SET`) → the payload types of every typed port the runtime opens
/// on it (`["PlanSetHeader", "PlanEntry"]`), with where each was found.
fn payloads_in_code() -> BTreeMap<String, Vec<(Vec<String>, String)>> {
    let mut files = Vec::new();
    sources(&repo().join("common/runtime/src"), &mut files);
    let mut out: BTreeMap<String, Vec<(Vec<String>, String)>> = BTreeMap::new();
    for (path, text) in &files {
        for (i, _) in text.match_indices("box::<") {
            let rest = &text[i + 6..];
            let Some(end) = rest.find('>') else { continue };
            let Some(call) = rest[end + 1..].strip_prefix('(') else { continue };
            let Some(name) = call.trim_start().strip_prefix("&names::") else { continue };
            let service: String = name.chars().take_while(|c| c.is_ascii_uppercase() || *c == '_').collect();
            let types = rest[..end].split(',').map(|t| t.trim().to_string()).collect();
            let line = text[..i].lines().count();
            out.entry(service).or_default().push((types, format!("{path}:{line}")));
        }
    }
    out
}

/// The constant's name of a service (`aura/plan_set` → `PLAN_SET`).
fn constant(spec: &names::ServiceSpec) -> String {
    spec.name.trim_start_matches("aura/").to_ascii_uppercase()
}

/// The payload types a service's table cell names (`TargetHeader` + `[Edge]` (…) →
/// TargetHeader, Edge): the code spans before any note in parentheses.
fn documented_payload(cell: &str) -> Vec<String> {
    let before_note = cell.split(" (").next().unwrap_or_default();
    spans(before_note).into_iter().map(|s| s.trim_matches(['[', ']']).to_string()).collect()
}

/// The code's payload of `spec` (one, whichever port opens it).
fn code_payload(code: &BTreeMap<String, Vec<(Vec<String>, String)>>, spec: &names::ServiceSpec) -> Vec<String> {
    let uses = code.get(&constant(spec)).unwrap_or_else(|| {
        panic!("no typed port (inbox::<T>(&names::{})) for {} in common/runtime/src", constant(spec), spec.name)
    });
    for (types, at) in uses {
        assert_eq!(types, &uses[0].0, "{}: {at} uses another payload than {}", spec.name, uses[0].1);
    }
    uses[0].0.clone()
}

fn spec_of<'a>(doc: &str, cell: &str) -> &'a names::ServiceSpec {
    let service = spans(cell).first().copied().unwrap_or_default();
    names::ALL
        .iter()
        .find(|s| s.name == service)
        .unwrap_or_else(|| panic!("{doc}: the service table lists `{service}`, which is not in names::ALL"))
}

#[test]
fn the_runtime_service_table_lists_every_service_with_its_payload() {
    let doc = "docs/runtime.md";
    let code = payloads_in_code();
    let rows = table(doc, &read(doc), "| service | payload |");
    let mut seen = BTreeSet::new();
    for row in &rows {
        let spec = spec_of(doc, &row[0]);
        assert!(seen.insert(spec.name), "{doc}: `{}` twice", spec.name);
        assert_eq!(
            documented_payload(&row[1]),
            code_payload(&code, spec),
            "{doc}: {}'s payload: docs vs code",
            spec.name
        );
    }
    let all: BTreeSet<&str> = names::ALL.iter().map(|s| s.name).collect();
    assert_eq!(seen, all, "{doc}: the service table must list every service of names::ALL");
}

#[test]
fn the_guides_service_table_has_the_bridges_services_and_their_settings() {
    let doc = "docs/bridges.md";
    let code = payloads_in_code();
    let rows = table(doc, &read(doc), "| service | payload | bridge's port |");
    let mut seen = BTreeSet::new();
    for row in &rows {
        let spec = spec_of(doc, &row[0]);
        seen.insert(spec.name);
        assert_eq!(
            documented_payload(&row[1]),
            code_payload(&code, spec),
            "{doc}: {}'s payload: docs vs code",
            spec.name
        );
        let numbers: Vec<usize> = row[3..7].iter().map(|c| c.parse().expect("a number")).collect();
        let want = [spec.buffer, spec.history, spec.max_publishers, spec.max_subscribers];
        assert_eq!(numbers, want, "{doc}: {}'s buffer, history, max publishers, max subscribers", spec.name);
    }
    let bridges = [&names::ACTUATION, &names::PLANT_STATE, &names::HEARTBEAT, &names::REPORT, &names::RUN_CONTROL];
    let want: BTreeSet<&str> = bridges.iter().map(|s| s.name).collect();
    assert_eq!(seen, want, "{doc}: the services a bridge opens");
}

#[test]
fn the_table_readers_read_what_they_are_given() {
    assert_eq!(items("0 `a: u32` (x, y), 4 pad, 8 `v: [f64; 8]`"), ["0 `a: u32` (x, y)", "4 pad", "8 `v: [f64; 8]`"]);
    assert_eq!(field("d", "T", "36 pad"), ("_pad".into(), 36));
    assert_eq!(field("d", "T", "0 header (cycle = the actuation's)"), ("header".into(), 0));
    assert_eq!(field("d", "T", "40 `start_ns`"), ("start_ns".into(), 40));
    assert_eq!(documented_payload("`TargetHeader` + `[Edge]` (children of `x`)"), ["TargetHeader", "Edge"]);
    assert_eq!(documented_payload("`CycleRecord` (numbered: `seq` 1, 2, …)"), ["CycleRecord"]);
}
