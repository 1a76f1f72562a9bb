//! The text form of a [`BenchReport`]: one block per section, each figure beside its target and a
//! verdict ("meets" / "BELOW"). The JSON form is the report's `Serialize`.

use std::fmt::{self, Display, Formatter};

use super::cache_size::CacheSizeReport;
use super::cluster::ClusterReport;
use super::default_search::SERVED_OVER_LOCAL_TARGET;
use super::learning::{LearningFigure, LearningReport};
use super::python_peer::PythonPeerReport;
use super::search_overhead::{PerNode, SearchOverheadReport};
use super::study::StudyReport;
use super::study_projection::{project_study, STUDY_GOAL_CPU_SECONDS};
use super::tree::TreeReport;
use super::{BenchReport, GrpcBenchReport};

impl Display for BenchReport {
    fn fmt(&self, f: &mut Formatter<'_>) -> fmt::Result {
        let machine = &self.machine;
        writeln!(
            f,
            "cursus bench — {} ({} cores), {}, load {}; {:.1} s per timed measurement",
            machine.cpu,
            machine.cores,
            machine.os,
            machine.load_average.as_deref().unwrap_or("unknown"),
            self.seconds_per_measurement
        )?;
        section(f, &self.learning, write_learning)?;
        section(f, &self.python_peer, write_python_peer)?;
        section(f, &self.search_overhead, write_search_overhead)?;
        section(f, &self.tree, write_tree)?;
        section(f, &self.cache_size, write_cache_size)?;
        section(f, &self.grpc, write_grpc)?;
        section(f, &self.cluster, write_cluster)?;
        section(f, &self.study, write_study)
    }
}

/// Writes a section with `write` if it was run; nothing if it was not.
fn section<T>(
    f: &mut Formatter<'_>,
    figures: &Option<T>,
    write: fn(&mut Formatter<'_>, &T) -> fmt::Result,
) -> fmt::Result {
    figures.as_ref().map_or(Ok(()), |figures| write(f, figures))
}

fn verdict(meets: bool) -> &'static str {
    if meets {
        "meets"
    } else {
        "BELOW"
    }
}

fn millions(rate: f64) -> String {
    format!("{:.2} M", rate / 1e6)
}

fn write_learning(f: &mut Formatter<'_>, learning: &LearningReport) -> fmt::Result {
    writeln!(
        f,
        "\n1. Learning throughput, one thread (steps/s, learning included)"
    )?;
    writeln!(
        f,
        "   {:<42} {:>10} {:>10} {:>11}  {:<7} {:>11} {:>9}",
        "", "wall", "CPU time", "target", "", "steps", "table"
    )?;
    for figure in [&learning.key_corridor, &learning.block_dude] {
        write_learning_figure(f, figure)?;
    }
    let floor = &learning.floor;
    writeln!(
        f,
        "   {:<42} {:>10} {:>10}   {:.1} ns per step; KeyCorridor's learning step {:.2}× it",
        "dense-array floor Q-learner (10×10 grid)",
        millions(floor.steps_per_wall_second),
        millions(floor.steps_per_cpu_second),
        learning.floor_nanoseconds_per_step(),
        learning.key_corridor.learning_nanoseconds_per_step()
            / learning.floor_nanoseconds_per_step()
    )?;
    writeln!(
        f,
        "   (verdict on the CPU-time rate; table = Q-table states or stored tiles at the end;"
    )?;
    writeln!(
        f,
        "   environment alone = the same environments, random actions, no learner; ratio = CPU ns"
    )?;
    writeln!(f, "   per learning step / per environment step)")?;
    let projection = project_study(learning);
    writeln!(
        f,
        "   50-seed chapter-6 study, projected (recorded learning steps × CPU ns per learning step):"
    )?;
    for domain in [&projection.key_corridor, &projection.block_dude] {
        writeln!(
            f,
            "     {:<12} {:>6.2} G steps × {:>5.1} ns = {:>7.0} CPU-s",
            domain.steps.domain,
            (domain.steps.tree + domain.steps.test) as f64 * 1e-9,
            domain.nanoseconds_per_step,
            domain.cpu_seconds
        )?;
    }
    writeln!(
        f,
        "     both: {:.0} CPU-s, goal ≤ {STUDY_GOAL_CPU_SECONDS:.0}  {}",
        projection.total_cpu_seconds(),
        if projection.meets_goal() {
            "meets"
        } else {
            "BELOW"
        }
    )
}

fn write_learning_figure(f: &mut Formatter<'_>, figure: &LearningFigure) -> fmt::Result {
    let throughput = &figure.throughput;
    writeln!(
        f,
        "   {:<42} {:>10} {:>10} {:>11}  {:<7} {:>11} {:>9}",
        figure.name,
        millions(throughput.steps_per_wall_second),
        millions(throughput.steps_per_cpu_second),
        format!("≥ {}", millions(figure.target_steps_per_second)),
        verdict(figure.meets_target()),
        throughput.steps,
        figure.table_entries
    )?;
    let alone = &figure.environment_alone;
    writeln!(
        f,
        "     {:<40} {:>10} {:>10}   {:.1} of the {:.1} ns of a learning step (CPU time): ratio {:.2}×, goal ≤ {:.1}×  {}",
        "environment alone",
        millions(alone.steps_per_wall_second),
        millions(alone.steps_per_cpu_second),
        figure.environment_nanoseconds_per_step(),
        figure.learning_nanoseconds_per_step(),
        figure.ratio(),
        figure.target_ratio,
        verdict(figure.meets_target_ratio())
    )
}

fn write_python_peer(f: &mut Formatter<'_>, peer: &PythonPeerReport) -> fmt::Result {
    writeln!(
        f,
        "\n2. Python MiniGrid peer (KeyCorridor S4R3, dict Q-learner, view 5)"
    )?;
    match peer {
        PythonPeerReport::Measured {
            peer,
            rust_steps_per_second,
            ratio,
            target_ratio,
            python,
        } => {
            writeln!(
                f,
                "   Python: {:.0} steps/s ({} steps in {:.1} s, {} episodes, {} states; {})",
                peer.steps_per_second,
                peer.steps,
                peer.seconds,
                peer.episodes,
                peer.table_entries,
                python.display()
            )?;
            writeln!(
                f,
                "   Rust/Python: {ratio:.0}× (Rust {} steps/s CPU time)   target ≥ {target_ratio:.0}×  {}",
                millions(*rust_steps_per_second),
                verdict(ratio >= target_ratio)
            )
        }
        PythonPeerReport::Skipped { reason } => {
            writeln!(f, "   skipped, no ratio: {reason}")
        }
    }
}

fn write_search_overhead(f: &mut Formatter<'_>, search: &SearchOverheadReport) -> fmt::Result {
    writeln!(
        f,
        "\n3. Search overhead per node (synthetic, {} sources, L = {}, {} generators, unlimited)",
        search.sources, search.max_length, search.generators
    )?;
    let row = |f: &mut Formatter<'_>, name: &str, figure: &PerNode, target: Option<f64>| {
        let target = target.map_or(String::new(), |target| {
            format!(
                "target ≤ {target:.0} µs  {}",
                verdict(figure.microseconds_per_node <= target)
            )
        });
        let line = format!(
            "   {name:<42} {:>9.2} µs/node  ({} nodes, {:.3} s)  {target}",
            figure.microseconds_per_node, figure.nodes, figure.seconds
        );
        writeln!(f, "{}", line.trim_end())
    };
    row(
        f,
        "driver + LocalEvaluator, fresh sled cache",
        &search.driver_fresh_cache,
        Some(search.target_microseconds_per_node),
    )?;
    row(
        f,
        "the same, --speculation auto",
        &search.driver_speculating,
        Some(search.target_microseconds_per_node),
    )?;
    row(
        f,
        "driver, warm cache (all hits)",
        &search.driver_warm_cache,
        None,
    )?;
    row(
        f,
        "Search alone (next_batch/commit)",
        &search.search_alone,
        None,
    )
}

fn write_tree(f: &mut Formatter<'_>, tree: &TreeReport) -> fmt::Result {
    writeln!(
        f,
        "\n4. Full Block Dude tree (9 sources / pit, L = 3), fresh cache each run"
    )?;
    for run in &tree.runs {
        writeln!(
            f,
            "   {:<42} {} worker{} {:>8.2} s  {} nodes  speed-up {:.2}×  efficiency {:.0}%",
            run.method.label(),
            run.workers,
            if run.workers == 1 { " " } else { "s" },
            run.seconds,
            run.nodes,
            run.speedup,
            run.parallel_efficiency * 100.0
        )?;
    }
    Ok(())
}

/// Section 7: per domain, one line per generator: its time at W = 1, its speed-up at each W, the
/// critical-path bound as a speed-up, and at W = 64 the time over the bound and the compute per
/// budget.
fn write_cluster(f: &mut Formatter<'_>, cluster: &ClusterReport) -> fmt::Result {
    writeln!(
        f,
        "\n7. Simulated cluster (virtual time, real driver, --speculation auto), default budgets"
    )?;
    for domain in &cluster.domains {
        writeln!(
            f,
            "   {}: recorded tree of {} nodes, budget {} steps, durations at {} steps/s",
            domain.domain,
            domain.nodes,
            domain.budget,
            millions(domain.steps_per_second)
        )?;
        let counts: Vec<usize> = super::cluster::WORKER_COUNTS.to_vec();
        let header: Vec<String> = counts.iter().map(|w| format!("W={w:<4}")).collect();
        writeln!(
            f,
            "   {:<30} {:>9}  speed-up {}  bound   W=64/bound  compute/budget@64",
            "generator",
            "T(W=1) s",
            header.join(" ")
        )?;
        let mut generators: Vec<_> = domain.runs.iter().map(|run| run.generator).collect();
        generators.dedup();
        for generator in generators {
            let runs: Vec<_> = domain
                .runs
                .iter()
                .filter(|run| run.generator == generator)
                .collect();
            let speedups: Vec<String> = runs
                .iter()
                .map(|run| format!("{:<6.2}", run.speedup))
                .collect();
            let base = runs[0];
            let at_64 = runs.iter().find(|run| run.workers == 64).unwrap_or(&base);
            writeln!(
                f,
                "   {:<30} {:>9.2}           {} {:>6.2}  {:>10.2}  {:>17.2}",
                generator.to_string(),
                base.seconds,
                speedups.join(" "),
                base.seconds / base.bound_seconds.max(f64::MIN_POSITIVE),
                at_64.over_bound,
                at_64.compute_per_budget
            )?;
        }
    }
    Ok(())
}

fn write_cache_size(f: &mut Formatter<'_>, cache: &CacheSizeReport) -> fmt::Result {
    writeln!(f, "\n5. Cache size after the full Block Dude tree")?;
    writeln!(
        f,
        "   {} entries: raw policies {}, encoded {} ({:.1}× smaller), sled on disk {} ({:.2}× raw)",
        cache.entries,
        bytes(cache.raw_policy_bytes),
        bytes(cache.encoded_policy_bytes),
        cache.compression_ratio(),
        bytes(cache.disk_bytes),
        cache.disk_over_raw()
    )
}

/// `12.3 MiB`, `456.0 KiB`, `789 B`.
fn bytes(count: u64) -> String {
    match count {
        0..1024 => format!("{count} B"),
        1024..1_048_576 => format!("{:.1} KiB", count as f64 / 1024.0),
        _ => format!("{:.1} MiB", count as f64 / 1_048_576.0),
    }
}

/// Targets of the distributed layer (issue 4).
const GRPC_OVERHEAD_TARGET_MICROS: f64 = 200.0;
const GRPC_THROUGHPUT_TARGET: f64 = 5000.0;
const PARALLEL_EFFICIENCY_TARGET: f64 = 0.9;

fn write_grpc(f: &mut Formatter<'_>, grpc: &GrpcBenchReport) -> fmt::Result {
    let overhead = &grpc.overhead;
    writeln!(f)?;
    writeln!(f, "6. Distributed evaluation over gRPC (loopback)")?;
    writeln!(
        f,
        "   synthetic tree, {} sources, L = {} ({} nodes, instant evaluations, SourceTaskUtilityLazyDFS):",
        grpc.synthetic_sources, grpc.synthetic_max_length, overhead.local.evaluations
    )?;
    for (label, timing) in [
        ("local, 1 thread", overhead.local),
        ("gRPC, 1 in-process worker", overhead.one_worker),
        ("gRPC, 2 in-process workers", overhead.two_workers),
    ] {
        writeln!(
            f,
            "     {label:28} {:8.1} µs/node  {:7.0} evaluations/s",
            timing.micros_per_evaluation(),
            timing.evaluations_per_second()
        )?;
    }
    let extra = overhead.overhead_micros_per_evaluation();
    writeln!(
        f,
        "     gRPC overhead per node (1 worker − local)  {extra:8.1} µs   target ≤ {GRPC_OVERHEAD_TARGET_MICROS:.0} µs  {}",
        verdict(extra <= GRPC_OVERHEAD_TARGET_MICROS)
    )?;
    let rate = overhead.two_workers.evaluations_per_second();
    writeln!(
        f,
        "     evaluations/s with 2 workers              {rate:8.0}      target ≥ {GRPC_THROUGHPUT_TARGET:.0}     {}",
        verdict(rate >= GRPC_THROUGHPUT_TARGET)
    )?;
    match &grpc.block_dude_processes {
        Some(tree) => {
            let efficiency = tree.parallel_efficiency();
            writeln!(
                f,
                "   full Block Dude tree by depth on `cursus worker` processes: 1 worker {:.2} s, 2 workers {:.2} s",
                tree.one_worker.seconds, tree.two_workers.seconds
            )?;
            writeln!(
                f,
                "     parallel efficiency  {efficiency:.2}   target ≥ {PARALLEL_EFFICIENCY_TARGET}  {}",
                verdict(efficiency >= PARALLEL_EFFICIENCY_TARGET)
            )?;
        }
        None => writeln!(
            f,
            "   worker processes: skipped (no cursus executable given)"
        )?,
    }
    if let Some(search) = &grpc.default_search {
        let ratio = search.served_over_local();
        writeln!(
            f,
            "   default search to its result, median of {}: cursus run --workers 1 {:.3} s, coordinator + 1 cursus worker {:.3} s",
            search.local.len(),
            search.local_median(),
            search.served_median()
        )?;
        writeln!(
            f,
            "     served ÷ local  {ratio:.2}   target ≤ {SERVED_OVER_LOCAL_TARGET}  {}",
            verdict(ratio <= SERVED_OVER_LOCAL_TARGET)
        )?;
    }
    Ok(())
}

fn write_study(f: &mut Formatter<'_>, study: &StudyReport) -> fmt::Result {
    writeln!(f, "\n8. The chapter-6 study on workers")?;
    match &study.measured {
        Some(measured) => {
            writeln!(
                f,
                "   measured: KeyCorridor --seeds {} --seeds-in-flight 2, empty cache",
                super::study::MEASURED_SEEDS
            )?;
            writeln!(
                f,
                "   1 cursus worker {:.1} s, 2 workers {:.1} s: speed-up {:.2}×   target ≥ 1.80×  {}",
                measured.one_worker,
                measured.two_workers,
                measured.worker_speedup(),
                verdict(measured.worker_speedup() >= 1.8)
            )?;
            writeln!(
                f,
                "   local: 1 thread {:.1} s, 2 threads {:.1} s; 1 worker ÷ 1 thread {:.2}",
                measured.one_thread,
                measured.two_threads,
                measured.served_over_local()
            )?;
        }
        None => writeln!(
            f,
            "   measured: skipped (no cursus executable to start workers)"
        )?,
    }
    let (tree, test) = study.steps;
    writeln!(
        f,
        "   simulated (virtual time, the real experiment): {} ({} seeds, {} nodes; {} evaluation + {} test steps), durations at {} steps/s",
        study.recorded_file,
        study.seeds,
        study.nodes,
        tree,
        test,
        millions(study.steps_per_second)
    )?;
    let counts: Vec<usize> = {
        let mut counts: Vec<usize> = study.runs.iter().map(|run| run.seeds_in_flight).collect();
        counts.sort_unstable();
        counts.dedup();
        counts
    };
    let header: Vec<String> = counts.iter().map(|n| format!("N={n:<13}")).collect();
    writeln!(
        f,
        "   {:<4} {:>10}  speed-up (utilisation) with N seeds in flight: {}",
        "W",
        "T(N=1) s",
        header.join(" ")
    )?;
    let mut workers: Vec<usize> = study.runs.iter().map(|run| run.workers).collect();
    workers.dedup();
    for w in workers {
        let runs: Vec<_> = study.runs.iter().filter(|run| run.workers == w).collect();
        let cells: Vec<String> = counts
            .iter()
            .map(|&n| {
                runs.iter()
                    .find(|run| run.seeds_in_flight == n)
                    .map_or_else(
                        || format!("{:<15}", "-"),
                        |run| {
                            format!(
                                "{:<15}",
                                format!("{:.2} ({:.2})", run.speedup, run.utilisation)
                            )
                        },
                    )
            })
            .collect();
        writeln!(
            f,
            "   {:<4} {:>10.0}  {}",
            w,
            runs[0].seconds,
            cells.join(" ")
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::learning::Throughput;
    use super::super::tree::{TreeMethod, TreeRun};
    use super::super::MachineInfo;
    use super::*;

    fn report() -> BenchReport {
        let throughput = Throughput {
            steps: 50_000_000,
            episodes: 200_000,
            wall_seconds: 5.0,
            cpu_seconds: 4.0,
            steps_per_wall_second: 10e6,
            steps_per_cpu_second: 12.5e6,
        };
        let figure = |name: &str, target: f64, target_ratio: f64| LearningFigure {
            name: name.to_string(),
            throughput,
            target_steps_per_second: target,
            table_entries: 1234,
            environment_alone: Throughput {
                steps: 100_000_000,
                episodes: 250_000,
                wall_seconds: 2.0,
                cpu_seconds: 2.0,
                steps_per_wall_second: 50e6,
                steps_per_cpu_second: 50e6,
            },
            target_ratio,
        };
        BenchReport {
            machine: MachineInfo {
                cpu: "Test CPU".to_string(),
                cores: 2,
                os: "linux 6.1".to_string(),
                load_average: Some("1.00 0.50 0.25".to_string()),
            },
            seconds_per_measurement: 5.0,
            learning: Some(LearningReport {
                key_corridor: figure("KeyCorridor", 10e6, 1.4),
                block_dude: figure("Block Dude", 20e6, 4.0),
                floor: Throughput {
                    steps: 200_000_000,
                    episodes: 500_000,
                    wall_seconds: 2.0,
                    cpu_seconds: 2.0,
                    steps_per_wall_second: 100e6,
                    steps_per_cpu_second: 100e6,
                },
            }),
            python_peer: Some(PythonPeerReport::Skipped {
                reason: "cannot start `python3`".to_string(),
            }),
            search_overhead: None,
            tree: Some(TreeReport {
                runs: vec![TreeRun {
                    method: TreeMethod::ByDepth,
                    workers: 2,
                    nodes: 586,
                    seconds: 3.5,
                    speedup: 1.9,
                    parallel_efficiency: 0.95,
                }],
            }),
            cache_size: Some(CacheSizeReport {
                entries: 586,
                raw_policy_bytes: 3 * 1_048_576,
                encoded_policy_bytes: 1_048_576,
                disk_bytes: 6 * 1_048_576,
            }),
            grpc: None,
            cluster: None,
            study: None,
        }
    }

    #[test]
    fn each_figure_is_printed_beside_its_target_and_verdict() {
        let text = report().to_string();
        assert!(
            text.starts_with("cursus bench — Test CPU (2 cores)"),
            "{text}"
        );
        let lines: Vec<&str> = text.lines().collect();
        let key_corridor = lines.iter().find(|l| l.contains("KeyCorridor")).unwrap();
        assert!(key_corridor.contains("10.00 M") && key_corridor.contains("12.50 M"));
        assert!(key_corridor.contains("≥ 10.00 M") && key_corridor.contains("meets"));
        let block_dude = lines.iter().find(|l| l.contains("Block Dude ")).unwrap();
        assert!(block_dude.contains("BELOW"), "{block_dude}");
        // 50 M random steps/s = 20 ns per step; 12.5 M learning steps/s = 80 ns per step.
        let alone = lines
            .iter()
            .find(|l| l.contains("environment alone "))
            .unwrap();
        assert!(alone.contains("50.00 M"), "{alone}");
        assert!(
            alone.contains("20.0 of the 80.0 ns of a learning step"),
            "{alone}"
        );
        // 80 / 20 = 4.00×: over KeyCorridor's 1.4×, within Block Dude's 4×.
        let ratios: Vec<&&str> = lines.iter().filter(|l| l.contains("ratio 4.00×")).collect();
        assert_eq!(ratios.len(), 2, "{text}");
        assert!(ratios[0].contains("goal ≤ 1.4×  BELOW"), "{}", ratios[0]);
        assert!(ratios[1].contains("goal ≤ 4.0×  meets"), "{}", ratios[1]);
        // 100 M steps/s = 10 ns per step; KeyCorridor's 80 ns is 8× it.
        let floor = lines.iter().find(|l| l.contains("floor")).unwrap();
        assert!(
            floor.contains("10.0 ns per step; KeyCorridor's learning step 8.00× it"),
            "{floor}"
        );
        // Both learners at 80 ns: KeyCorridor's 53.10 G recorded steps → 4 248 CPU-s, Block
        // Dude's 1.07 G → 86 CPU-s, over the goal.
        let keycorridor = lines
            .iter()
            .find(|l| l.contains("keycorridor") && l.contains("G steps"))
            .unwrap();
        assert!(
            keycorridor.contains("53.10 G steps ×  80.0 ns =    4248 CPU-s"),
            "{keycorridor}"
        );
        assert!(
            text.contains("both: 4334 CPU-s, goal ≤ 1500  BELOW"),
            "{text}"
        );
        assert!(text.contains("skipped, no ratio: cannot start `python3`"));
        assert!(text.contains("2 workers     3.50 s  586 nodes  speed-up 1.90×  efficiency 95%"));
        assert!(text.contains("raw policies 3.0 MiB, encoded 1.0 MiB (3.0× smaller), sled on disk 6.0 MiB (2.00× raw)"));
        assert!(!text.contains("3. Search overhead"));
    }

    #[test]
    fn byte_counts_are_readable() {
        assert_eq!(bytes(789), "789 B");
        assert_eq!(bytes(2048), "2.0 KiB");
        assert_eq!(bytes(5 * 1_048_576 / 2), "2.5 MiB");
    }

    #[test]
    fn the_grpc_section_prints_each_target_and_verdict() {
        use super::super::default_search::DefaultSearchFigures;
        use super::super::grpc::{EfficiencyFigures, OverheadFigures, RunTiming};
        let timing = |seconds| RunTiming {
            evaluations: 87,
            seconds,
        };
        let mut full = report();
        full.grpc = Some(GrpcBenchReport {
            synthetic_sources: 5,
            synthetic_max_length: 3,
            overhead: OverheadFigures {
                local: timing(0.0172),
                one_worker: timing(0.0258),
                two_workers: timing(0.0129),
            },
            block_dude_processes: Some(EfficiencyFigures {
                one_worker: timing(2.0),
                two_workers: timing(1.25),
            }),
            default_search: Some(DefaultSearchFigures {
                local: vec![0.30, 0.28, 0.29],
                served: vec![0.36, 0.33, 0.34],
            }),
        });
        let text = full.to_string();
        assert!(
            text.contains("6. Distributed evaluation over gRPC"),
            "{text}"
        );
        // (0.0258 − 0.0172) s over 86 intervals = 100 µs: meets ≤ 200 µs; 86 / 0.0129 s = 6667/s: meets.
        assert!(text.contains("100.0 µs   target ≤ 200 µs  meets"), "{text}");
        assert!(text.contains("6667      target ≥ 5000     meets"), "{text}");
        // Medians 0.34 and 0.29 s: 1.17, within 1.2.
        assert!(
            text.contains("coordinator + 1 cursus worker 0.340 s")
                && text.contains("served ÷ local  1.17   target ≤ 1.2  meets"),
            "{text}"
        );
        // 2.0 / (2 × 1.25) = 0.80: below 0.9.
        assert!(
            text.contains("parallel efficiency  0.80   target ≥ 0.9  BELOW"),
            "{text}"
        );
    }
}
