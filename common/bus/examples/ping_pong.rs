//! The bus alone: one-way latency of a `PlantState` between two processes, each asleep in
//! a WaitSet (the way every AURA module waits), over N round trips.
//!   cargo run -p aura-bus --example ping_pong [N]
//! The parent publishes `ping` and waits for `pong`; the child (this program re-run with
//! `--pong`) answers each ping. Both stamp with CLOCK_MONOTONIC; a one-way latency is
//! publish → the receiver has the sample, wake-up included.
use aura_bus::iceoryx2::prelude::*;
use aura_bus::names::ServiceSpec;
use aura_bus::*;
use std::time::Duration;

const PING: ServiceSpec =
    ServiceSpec { name: "bench/ping", buffer: 4, history: 0, max_publishers: 2, max_subscribers: 2 };
const PONG: ServiceSpec = ServiceSpec { name: "bench/pong", ..PING };

fn waitset() -> WaitSet<ipc::Service> {
    WaitSetBuilder::new().create::<ipc::Service>().expect("waitset")
}

fn pong(run_id: u64) {
    let group = Group::for_run(run_id);
    let bus = Bus::join(&group, Module::Executor, run_id).unwrap();
    let rx = bus.inbox::<PlantState>(&PING).unwrap();
    let tx = bus.outbox::<PlantState>(&PONG).unwrap();
    let ws = waitset();
    let _g = ws.attach_notification(rx.listener()).unwrap();
    loop {
        let _ = ws.wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, Duration::from_secs(5));
        rx.take_events();
        while let Some(m) = rx.receive().unwrap() {
            if m.header.cycle == u64::MAX {
                return;
            }
            // Send back when the ping arrived, in the pong's payload.
            let mut reply = m;
            reply.state = Vector::from_slice(&[(monotonic_ns() - m.header.stamp_ns) as f64]);
            reply.header = bus.header(m.header.cycle);
            tx.send(reply).unwrap();
        }
    }
}

#[derive(Debug, clap::Parser)]
struct Args {
    /// Round trips to time.
    #[arg(default_value_t = 5000)]
    n: u64,
    /// Be the child that answers every ping of this run id (the parent starts it).
    #[arg(long, hide = true)]
    pong: Option<u64>,
}

fn main() {
    let args = <Args as clap::Parser>::parse();
    if let Some(run_id) = args.pong {
        pong(run_id);
        return;
    }
    let n = args.n;
    let run_id = std::process::id() as u64 | 0xbe00_0000_0000;
    let group = Group::for_run(run_id);
    group.create_root().unwrap();
    {
        let bus = Bus::join(&group, Module::Synchroniser, run_id).unwrap();
        let tx = bus.outbox::<PlantState>(&PING).unwrap();
        let rx = bus.inbox::<PlantState>(&PONG).unwrap();
        let mut child = std::process::Command::new(std::env::current_exe().unwrap())
            .args(["--pong", &run_id.to_string()])
            .spawn()
            .unwrap();
        let ws = waitset();
        let _g = ws.attach_notification(rx.listener()).unwrap();
        std::thread::sleep(Duration::from_millis(300)); // the child's ports connect
        let (mut there, mut back) = (Vec::new(), Vec::new());
        for k in 0..n {
            tx.send(PlantState { header: bus.header(k), state: Vector::default() }).unwrap();
            loop {
                let _ =
                    ws.wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, Duration::from_secs(1));
                rx.take_events();
                if let Some(m) = rx.receive().unwrap() {
                    there.push(m.state.v[0] * 1e-3);
                    back.push((monotonic_ns() - m.header.stamp_ns) as f64 * 1e-3);
                    break;
                }
            }
        }
        tx.send(PlantState { header: bus.header(u64::MAX), state: Vector::default() }).unwrap();
        let _ = child.wait();
        for (name, v) in [("ping (parent → child)", &there), ("pong (child → parent)", &back)] {
            let pct = |q| aura_stats::quantile_of(v, q).unwrap_or(f64::NAN);
            println!(
                "{name}: n = {}, one-way µs p50 {:.1}, p99 {:.1}, max {:.1}",
                v.len(),
                pct(0.5),
                pct(0.99),
                pct(1.0)
            );
        }
    }
    group.remove_leftovers();
}
