//! `aura bench …`: timing benchmarks.
use anyhow::Result;
use clap::Subcommand;
use std::process::ExitCode;

#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Wall time of the recovery optimiser (car, c = 1) against b, on 1 and 2 threads.
    Optimiser(crate::bench_optimiser::OptimiserBenchArgs),
    /// Every planner on every shipped scene over several seeds: iteration rate, time to
    /// first solution, cost at 1, 5, 10 and 20 s (medians), beside the OMPL anchors.
    Planners(crate::bench_planners::PlannerBenchArgs),
    /// Cost of one serial iteration against the size of the tree (10 … 10⁵ nodes), every
    /// planner on the shipped scenes and their 4×-area versions.
    #[command(long_about = crate::bench_tree_sizes::LONG_ABOUT)]
    TreeSizes(crate::bench_tree_sizes::TreeSizeBenchArgs),
    /// Where a serial iteration's time goes (sample, select, edge, witness, prune, insert)
    /// at 10³, 10⁵ and 10⁶ nodes, beside the floor: one edge propagated and checked alone.
    #[command(long_about = crate::bench_profile::LONG_ABOUT)]
    Profile(crate::bench_profile::ProfileBenchArgs),
    /// One in-process replanning session (offline, then N × find next root, re-root, search):
    /// re-root and search time per cycle, search rate against a fresh planner's, SST's
    /// witnesses per tree node, memory.
    #[command(long_about = crate::bench_replan::LONG_ABOUT)]
    Replan(crate::bench_replan::ReplanBenchArgs),
    /// The learned pushing model's batched forward and backward passes (b samples × Adam
    /// steps) against one 1 s control interval.
    PushingModel(crate::bench_pushing::PushingBenchArgs),
    /// One actuation → plant-state round trip over the real bus against a bridge program
    /// (default: the built-in bridge): p50/p95/p99/max, the bridge SDK's own cost.
    #[command(long_about = crate::bench_bridge::LONG_ABOUT)]
    Bridge(crate::bench_bridge::BridgeBenchArgs),
}

pub fn run(cmd: BenchCommand) -> Result<ExitCode> {
    match cmd {
        BenchCommand::Optimiser(a) => crate::bench_optimiser::run(a),
        BenchCommand::Planners(a) => crate::bench_planners::run(a),
        BenchCommand::TreeSizes(a) => crate::bench_tree_sizes::run(a),
        BenchCommand::Profile(a) => crate::bench_profile::run(a),
        BenchCommand::Replan(a) => crate::bench_replan::run(a),
        BenchCommand::PushingModel(a) => crate::bench_pushing::run(a),
        BenchCommand::Bridge(a) => crate::bench_bridge::run(a),
    }
}
