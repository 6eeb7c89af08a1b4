#!/usr/bin/env bash
# Soak benchmark: a realtime run of 2 000 cycles (config/scenarios/car_soak.toml), the RSS
# and the minor page faults of every process sampled once a second, then: cycles on disk against cycles executed,
# missed slots, RSS at cycle 500 and at the end, and the schedule's drift (each plant
# answer against t0 + (k - k0)·Δt·time_scale from its anchor: a leg's first cycle or one
# that missed its slot; each command against its slot).
#   deploy/soak.sh [OUT_DIR]        (default runs/soak; PROFILE=release by default)
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
out="${1:-$here/runs/soak}"
profile="${PROFILE:-release}"
cargo build --profile "$profile" -p aura -p aura-supervisor -p aura-executor -p aura-replanner \
    -p aura-optimiser -p aura-synchroniser -p aura-sim-bridge -p aura-mppi-service >&2
bin="$here/target/$([ "$profile" = dev ] && echo debug || echo "$profile")"
mkdir -p "$out"
scenario="$out/car_soak.toml"
sed -e "s|^scene = \"../scenes/|scene = \"$here/config/scenes/|" "$here/config/scenarios/car_soak.toml" > "$scenario"
run="$out/run"
rm -rf "$run"
AURA_NO_PROGRESS=1 "$bin/aura-supervisor" "$scenario" --out "$run" 2> "$out/run.stderr" &
sup=$!
echo "t_s,cycles,module,pid,rss_kb,minflt" > "$out/rss.csv"
start=$(date +%s.%N)
while kill -0 "$sup" 2>/dev/null; do
    if [ -f "$run/processes.csv" ]; then
        rows=$(($(wc -l < "$run/trajectory.csv" 2>/dev/null || echo 1) - 1))
        now=$(date +%s.%N)
        tail -n +2 "$run/processes.csv" | while IFS=, read -r module pid _; do
            rss=$(awk '/^VmRSS/ {print $2}' "/proc/$pid/status" 2>/dev/null || true)
            flt=$(awk '{print $10}' "/proc/$pid/stat" 2>/dev/null || true)
            [ -n "$rss" ] && echo "$(echo "$now - $start" | bc),$rows,$module,$pid,$rss,$flt"
        done >> "$out/rss.csv"
        rss=$(awk '/^VmRSS/ {print $2}' "/proc/$sup/status" 2>/dev/null || true)
        flt=$(awk '{print $10}' "/proc/$sup/stat" 2>/dev/null || true)
        [ -n "$rss" ] && echo "$(echo "$now - $start" | bc),$rows,supervisor,$sup,$rss,$flt" >> "$out/rss.csv"
    fi
    sleep 1
done
wait "$sup" || echo "supervisor exit $?" >&2
python3 - "$run" "$out" <<'PY' | tee "$out/soak.txt"
import csv, json, sys, statistics as st
run, out = sys.argv[1], sys.argv[2]
summary = json.load(open(f"{run}/summary.json"))
traj = list(csv.DictReader(open(f"{run}/trajectory.csv")))
cycles_on_disk = [int(r["cycle"]) for r in traj]
print(f"outcome: {summary['outcome']}; cycles executed (synchroniser): {summary['cycles']}; rows on disk: {len(traj)}; contiguous 1..n: {cycles_on_disk == list(range(1, len(traj) + 1))}")
log = open(f"{run}/logs/synchroniser.log").read()
import re
reanchored = {int(m) for m in re.findall(r"missed its slot[^\n]*? cycle=(\d+)", log)}
print(f"missed slots: {log.count('missed its slot')}; laps done: {log.count('lap done')}; fallbacks: {summary.get('fallback_counts')}")
rlog = open(f"{run}/logs/replanner.log").read()
print(f"replanner heap: {'reserved' if 'heap reserved' in rlog else 'no reserve'}; outgrew it: {'outgrew' in rlog}")
rows = list(csv.DictReader(open(f"{out}/rss.csv")))
for m in ["bridge", "executor", "replanner", "optimiser", "synchroniser", "supervisor"]:
    r = [x for x in rows if x["module"] == m]
    if not r:
        continue
    at500 = next((x for x in r if int(x["cycles"]) >= 500), r[0])
    last = [x for x in r if int(x["cycles"]) >= int(at500["cycles"])]
    faults = int(r[-1]["minflt"]) - int(at500["minflt"]) if r[-1].get("minflt") and at500.get("minflt") else None
    print(f"rss {m:12s}: at cycle {at500['cycles']:>5s} {int(at500['rss_kb'])/1024:7.1f} MiB, at cycle {r[-1]['cycles']:>5s} {int(r[-1]['rss_kb'])/1024:7.1f} MiB, "
          f"range from there {min(int(x['rss_kb']) for x in last)/1024:.1f}–{max(int(x['rss_kb']) for x in last)/1024:.1f} MiB, max {max(int(x['rss_kb']) for x in r)/1024:7.1f} MiB, "
          f"minor page faults from there {faults}")
hold = {int(r["cycle"]) for r in traj if r["source"] == "2"}
answers, commands = {}, {}
for r in csv.DictReader(open(f"{run}/cycles.csv")):
    if r["what"] == "hop:plant_state":
        answers[int(r["cycle"])] = float(r["start_s"])
    if r["what"] == "hop:command":
        commands[int(r["cycle"])] = float(r["start_s"])
scenario = open(f"{out}/car_soak.toml").read()
step = 1.0 * float(scenario.split("time_scale = ")[1].split()[0])
drift, late, k0 = [], [], None
for k in sorted(answers):
    if k in hold or (k - 1) in hold or k in reanchored or k0 is None or (k - 1) not in answers:
        k0 = k  # a leg's first applied cycle anchors its schedule
        continue
    drift.append(abs(answers[k] - (answers[k0] + (k - k0) * step)))
    if k in commands and (k - 1) in answers:
        late.append(commands[k] - answers[k - 1])
q = lambda v, p: sorted(v)[min(len(v) - 1, int(p * len(v)))] * 1e3
print(f"plant answers vs t0 + (k-k0)·Δt·time_scale over {len(drift)} cycles: p50 {q(drift,.5):.3f} ms, p99 {q(drift,.99):.3f} ms, max {max(drift)*1e3:.3f} ms; last {drift[-1]*1e3:.3f} ms")
print(f"command published after its slot began (previous answer): p50 {q(late,.5):.3f} ms, p99 {q(late,.99):.3f} ms, max {max(late)*1e3:.3f} ms")
PY
