//! `guard plan compare`: the paper's coverage experiment, reproduced.
//!
//! For one and for two drones: back-and-forth once (it is deterministic),
//! then seeded trials of AS, MMAS and the best solver (and, for two drones,
//! the best solver on GUARD's optimised split). Prints a table, writes it as
//! JSON and CSV, and draws a bar chart of mean energy beside the paper's.

use crate::files::write_file;
use crate::plan_opts::PlanOpts;
use anyhow::Result;
use guard_core::farm::Farm;
use guard_core::plan::solvers::SolverKind;
use guard_core::plan::split::{SplitMethod, SplitObjective};
use guard_core::plan::{PlanConfig, plan_prepared, prepare};
use serde::Serialize;
use std::fmt::Write;
use std::path::Path;

/// The paper's means over valid trials (kJ) and valid trials out of 30.
const PAPER: [(usize, &str, f64, Option<usize>); 6] = [
    (1, "back-and-forth", 164.7, None),
    (1, "as", 154.9, Some(28)),
    (1, "mmas", 156.6, Some(26)),
    (2, "back-and-forth", 179.8, None),
    (2, "as", 156.6, Some(19)),
    (2, "mmas", 156.8, Some(18)),
];

#[derive(Serialize)]
struct Row {
    drones: usize,
    solver: String,
    split: String,
    trials: usize,
    valid: usize,
    mean_energy_kj: f64,
    best_energy_kj: f64,
    worst_energy_kj: f64,
    mean_longest_tour_kj: f64,
    mean_distance_m: f64,
    mean_turn_deg: f64,
    mean_ms_per_trial: f64,
    paper_mean_energy_kj: Option<f64>,
    paper_valid_of_30: Option<usize>,
}

impl Row {
    /// The measured columns in table order, each with the decimals the
    /// table shows.
    fn measures(&self) -> [(f64, usize); 7] {
        [
            (self.mean_energy_kj, 2),
            (self.best_energy_kj, 2),
            (self.worst_energy_kj, 2),
            (self.mean_longest_tour_kj, 2),
            (self.mean_distance_m, 1),
            (self.mean_turn_deg, 1),
            (self.mean_ms_per_trial, 1),
        ]
    }
}

fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// Seconds between progress lines within a solver's trials.
const PROGRESS_EVERY_S: f64 = 5.0;

/// One solver run of the comparison: the solver, the split, what the split
/// minimises, and its number of trials.
type SolverRun = (SolverKind, SplitMethod, SplitObjective, usize);

/// The runs for a number of drones: back-and-forth once, then AS, MMAS and
/// the best solver on the configured split, and for two drones the best
/// solver on each objective of the optimised split.
fn solver_runs(drones: usize, base: &PlanConfig, trials: usize) -> Vec<SolverRun> {
    let obj = base.split_objective;
    let mut runs = vec![
        (SolverKind::BackAndForth, base.split, obj, 1),
        (SolverKind::As, base.split, obj, trials),
        (SolverKind::Mmas, base.split, obj, trials),
        (SolverKind::Best, base.split, obj, trials),
    ];
    if drones == 2 {
        for objective in [SplitObjective::Longest, SplitObjective::Total] {
            runs.push((SolverKind::Best, SplitMethod::Optimized, objective, trials));
        }
    }
    runs
}

/// Runs the comparison.
pub fn run(farm: &Farm, opts: &PlanOpts, trials: usize, out_dir: &Path) -> Result<()> {
    let mut rows = Vec::new();
    // Progress on standard error, a line as each solver run starts and ends.
    let total_runs: usize = [1, 2]
        .map(|d| solver_runs(d, &PlanConfig::default(), trials).len())
        .iter()
        .sum();
    let mut run_no = 0;
    for drones in [1usize, 2] {
        let mut o = opts.clone();
        o.drones = drones;
        if drones == 2 && o.split == "optimized" {
            o.split = "strips".into();
        }
        let base = o.config()?;
        let prep = prepare(farm, &base).map_err(|e| {
            anyhow::anyhow!("cannot plan '{}' for {drones} drone(s): {e}", farm.name)
        })?;
        let runs = solver_runs(drones, &base, trials);
        for (solver, split, split_objective, n) in runs {
            run_no += 1;
            let split_name = if drones == 1 {
                "-".to_string()
            } else {
                match split {
                    SplitMethod::Strips => "strips (paper)".into(),
                    SplitMethod::Optimized => match split_objective {
                        SplitObjective::Longest => "optimized (longest)".into(),
                        SplitObjective::Total => "optimized (total)".into(),
                    },
                    SplitMethod::Threshold { x_m } => format!("x <= {x_m}"),
                }
            };
            let what = format!(
                "[{run_no}/{total_runs}] {drones} drone(s), {}, split {split_name}",
                solver.name()
            );
            eprintln!("{what}: {n} trial(s)");
            let mut last_report = std::time::Instant::now();
            let cfg = PlanConfig {
                solver,
                split,
                split_objective,
                ..base.clone()
            };
            let (mut energies, mut longest, mut dists, mut turns) =
                (vec![], vec![], vec![], vec![]);
            let mut valid = 0;
            let mut ms = 0.0;
            for t in 0..n {
                let cfg = PlanConfig {
                    seed: base.seed + t as u64,
                    ..cfg.clone()
                };
                let started = std::time::Instant::now();
                let p = plan_prepared(farm, &cfg, &prep).map_err(|e| anyhow::anyhow!("{e}"))?;
                ms += started.elapsed().as_secs_f64() * 1e3;
                if last_report.elapsed().as_secs_f64() >= PROGRESS_EVERY_S && t + 1 < n {
                    eprintln!("{what}: trial {} of {n}", t + 1);
                    last_report = std::time::Instant::now();
                }
                if p.drones.iter().all(|d| d.valid) {
                    valid += 1;
                    energies.push(p.total_energy_kj);
                    longest.push(p.longest_tour_energy_kj);
                    dists.push(p.drones.iter().map(|d| d.distance_m).sum());
                    turns.push(p.drones.iter().map(|d| d.turn_deg).sum());
                }
            }

            let paper = PAPER.iter().find(|(d, s, _, _)| {
                *d == drones && *s == solver.name() && !matches!(split, SplitMethod::Optimized)
            });
            rows.push(Row {
                drones,
                solver: solver.name().into(),
                split: split_name,
                trials: n,
                valid,
                mean_energy_kj: mean(&energies),
                best_energy_kj: energies.iter().copied().fold(f64::INFINITY, f64::min),
                worst_energy_kj: energies.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                mean_longest_tour_kj: mean(&longest),
                mean_distance_m: mean(&dists),
                mean_turn_deg: mean(&turns),
                mean_ms_per_trial: ms / n.max(1) as f64,
                paper_mean_energy_kj: paper.map(|p| p.2),
                paper_valid_of_30: paper.and_then(|p| p.3),
            });
            let r = rows.last().expect("just pushed");
            eprintln!(
                "[{run_no}/{total_runs}] {} drone(s), {:<14} {:<22} done: {}/{} valid, mean {:.2} kJ",
                drones, r.solver, r.split, r.valid, r.trials, r.mean_energy_kj
            );
        }
    }
    let mut table = String::new();
    let _ = writeln!(
        table,
        "| drones | solver | split | valid | mean kJ | best kJ | worst kJ | longest tour kJ | distance m | turn deg | ms/trial | paper mean kJ (valid/30) |"
    );
    let _ = writeln!(table, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut csv = String::from(
        "drones,solver,split,trials,valid,mean_energy_kj,best_energy_kj,worst_energy_kj,mean_longest_tour_kj,mean_distance_m,mean_turn_deg,mean_ms_per_trial,paper_mean_energy_kj,paper_valid_of_30\n",
    );
    for r in &rows {
        let paper = match (r.paper_mean_energy_kj, r.paper_valid_of_30) {
            (Some(e), Some(v)) => format!("{e:.1} ({v}/30)"),
            (Some(e), None) => format!("{e:.1}"),
            _ => "-".into(),
        };
        let shown: Vec<String> = r
            .measures()
            .iter()
            .map(|(v, d)| format!("{v:.d$}"))
            .collect();
        let full: Vec<String> = r
            .measures()
            .iter()
            .map(|(v, _)| format!("{v:.4}"))
            .collect();
        let _ = writeln!(
            table,
            "| {} | {} | {} | {}/{} | {} | {paper} |",
            r.drones,
            r.solver,
            r.split,
            r.valid,
            r.trials,
            shown.join(" | ")
        );
        let opt = |x: Option<String>| x.unwrap_or_default();
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{},{}",
            r.drones,
            r.solver,
            r.split,
            r.trials,
            r.valid,
            full.join(","),
            opt(r.paper_mean_energy_kj.map(|x| x.to_string())),
            opt(r.paper_valid_of_30.map(|x| x.to_string()))
        );
    }
    print!("{table}");
    write_file(
        &out_dir.join("compare.json"),
        &(serde_json::to_string_pretty(&rows)? + "\n"),
    )?;
    write_file(&out_dir.join("compare.csv"), &csv)?;
    let labels = ["back-and-forth", "as", "mmas", "best"];
    let groups: Vec<String> = labels.iter().map(|s| s.to_string()).collect();
    let pick = |drones: usize, paper: bool| -> Vec<Option<f64>> {
        labels
            .iter()
            .map(|s| {
                if paper {
                    PAPER
                        .iter()
                        .find(|p| p.0 == drones && p.1 == *s)
                        .map(|p| p.2)
                } else {
                    rows.iter()
                        .find(|r| {
                            r.drones == drones
                                && r.solver == *s
                                && !r.split.starts_with("optimized")
                        })
                        .map(|r| r.mean_energy_kj)
                }
            })
            .collect()
    };
    let series = vec![
        ("paper, 1 drone".to_string(), pick(1, true)),
        ("GUARD, 1 drone".to_string(), pick(1, false)),
        ("paper, 2 drones".to_string(), pick(2, true)),
        ("GUARD, 2 drones".to_string(), pick(2, false)),
    ];
    let svg = crate::svg::bar_chart(
        &format!(
            "{}: mean energy of valid tours ({} trials, paper's split)",
            farm.name, trials
        ),
        "energy, kJ",
        &groups,
        &series,
    );
    write_file(&out_dir.join("compare.svg"), &svg)?;
    eprintln!(
        "wrote {}/compare.json, compare.csv and compare.svg",
        out_dir.display()
    );
    Ok(())
}
