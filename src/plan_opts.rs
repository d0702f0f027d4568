//! The planner's options, shared by `guard plan` and `guard plan compare`,
//! and their translation into the core's `PlanConfig`. Parsing only: it
//! reads no file and plans nothing.

use anyhow::{Context, Result, bail};
use clap::Args;
use guard_core::plan::PlanConfig;
use guard_core::plan::grid::camera_spacing_m;
use guard_core::plan::solvers::SolverKind;
use guard_core::plan::split::{SplitMethod, SplitObjective};

/// Options shared by `plan` and `plan compare`.
#[derive(Args, Debug, Clone)]
pub struct PlanOpts {
    /// Number of drones (one station each).
    #[arg(long, default_value_t = 1)]
    pub drones: usize,
    /// back-and-forth, as, mmas or best.
    #[arg(long, default_value = "best")]
    pub solver: String,
    /// Seed of every random choice.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Waypoint spacing, metres (the paper: 38).
    #[arg(long)]
    pub spacing_m: Option<f64>,
    /// Derive the spacing from a nadir camera of this horizontal field of
    /// view, degrees (with --overlap and --altitude-m).
    #[arg(long, conflicts_with = "spacing_m")]
    pub camera_fov_deg: Option<f64>,
    /// Overlap of neighbouring camera footprints, 0..1.
    #[arg(long, default_value_t = 0.2)]
    pub overlap: f64,
    /// Flight altitude above ground, metres.
    #[arg(long, default_value_t = 15.0)]
    pub altitude_m: f64,
    /// Clearance kept sideways from obstacles and no-fly zones, metres.
    #[arg(long, default_value_t = 3.0)]
    pub clearance_m: f64,
    /// Clearance kept above an obstacle to fly over it, metres.
    #[arg(long, default_value_t = 10.0)]
    pub vertical_clearance_m: f64,
    /// Margin kept inside the boundary, metres.
    #[arg(long, default_value_t = 2.0)]
    pub boundary_margin_m: f64,
    /// Grid rotation, degrees counter-clockwise from east.
    #[arg(long, default_value_t = 0.0)]
    pub grid_angle_deg: f64,
    /// Grid shift in its own frame, metres: X,Y.
    #[arg(long, value_parser = parse_pair, allow_hyphen_values = true)]
    pub grid_offset_m: Option<[f64; 2]>,
    /// Multi-drone split: strips (the paper's), optimized, or x:METRES.
    #[arg(long, default_value = "strips")]
    pub split: String,
    /// What the optimized split minimises: longest or total.
    #[arg(long, default_value = "longest")]
    pub split_objective: String,
    /// Station ids to use, one per drone, comma separated.
    #[arg(long, value_delimiter = ',')]
    pub stations: Vec<String>,
    /// Ants per iteration (AS, MMAS; the paper: 414).
    #[arg(long)]
    pub ants: Option<usize>,
    /// Iterations (AS, MMAS; the paper: 138).
    #[arg(long)]
    pub iterations: Option<usize>,
    /// AS/MMAS evaporation rate rho (the paper: 0.01336).
    #[arg(long)]
    pub evaporation: Option<f64>,
    /// AS/MMAS pheromone exponent alpha (the paper: 2.391).
    #[arg(long)]
    pub alpha: Option<f64>,
    /// AS/MMAS heuristic exponent beta (the paper: 3.985).
    #[arg(long)]
    pub beta: Option<f64>,
    /// MMAS pheromone bounds MIN,MAX (the paper: 1.0,2.027; MAX is also the
    /// initial pheromone).
    #[arg(long, value_parser = parse_pair)]
    pub tau: Option<[f64; 2]>,
    /// AS/MMAS deposit constant Q (an ant deposits Q / energy in kJ).
    #[arg(long)]
    pub deposit_q: Option<f64>,
    /// Best solver: independent restarts.
    #[arg(long)]
    pub restarts: Option<usize>,
    /// Best solver: double-bridge kicks per restart.
    #[arg(long)]
    pub kicks: Option<usize>,
    /// The paper's rule: no detours round obstacles; a tour that needs a
    /// blocked edge is invalid.
    #[arg(long)]
    pub direct_only: bool,
}

fn parse_pair(s: &str) -> std::result::Result<[f64; 2], String> {
    let parts: Vec<&str> = s.split(',').collect();
    if parts.len() != 2 {
        return Err(format!("expected X,Y (two numbers), got '{s}'"));
    }
    let num = |p: &str| p.trim().parse::<f64>().map_err(|e| format!("'{p}': {e}"));
    Ok([num(parts[0])?, num(parts[1])?])
}

impl PlanOpts {
    /// The core's configuration from these options.
    pub fn config(&self) -> Result<PlanConfig> {
        let mut cfg = PlanConfig {
            drones: self.drones,
            seed: self.seed,
            altitude_m: self.altitude_m,
            clearance_m: self.clearance_m,
            vertical_clearance_m: self.vertical_clearance_m,
            boundary_margin_m: self.boundary_margin_m,
            stations: self.stations.clone(),
            direct_edges_only: self.direct_only,
            ..PlanConfig::default()
        };
        cfg.solver = SolverKind::parse(&self.solver).with_context(|| {
            format!(
                "--solver '{}': expected back-and-forth, as, mmas or best",
                self.solver
            )
        })?;
        if let Some(s) = self.spacing_m {
            cfg.grid.spacing_m = s;
        }
        if let Some(fov) = self.camera_fov_deg {
            if !(fov > 0.0 && fov < 180.0 && (0.0..1.0).contains(&self.overlap)) {
                bail!(
                    "--camera-fov-deg must be in (0, 180) and --overlap in [0, 1), got {fov} and {}",
                    self.overlap
                );
            }
            cfg.grid.spacing_m = camera_spacing_m(self.altitude_m, fov, self.overlap);
        }
        cfg.grid.angle_deg = self.grid_angle_deg;
        if let Some(o) = self.grid_offset_m {
            cfg.grid.offset_m = o;
        }
        cfg.split = match self.split.as_str() {
            "strips" | "paper" => SplitMethod::Strips,
            "optimized" | "optimised" => SplitMethod::Optimized,
            s if s.starts_with("x:") => SplitMethod::Threshold {
                x_m: s[2..].parse().with_context(|| {
                    format!("--split '{s}': the threshold after x: must be a number of metres")
                })?,
            },
            s => bail!("--split '{s}': expected strips, optimized or x:METRES"),
        };
        cfg.split_objective = match self.split_objective.as_str() {
            "longest" => SplitObjective::Longest,
            "total" => SplitObjective::Total,
            s => bail!("--split-objective '{s}': expected longest or total"),
        };
        if let Some(a) = self.ants {
            cfg.aco.ants = a;
        }
        if let Some(i) = self.iterations {
            cfg.aco.iterations = i;
        }
        if let Some(x) = self.evaporation {
            cfg.aco.evaporation = x;
        }
        if let Some(x) = self.alpha {
            cfg.aco.alpha = x;
        }
        if let Some(x) = self.beta {
            cfg.aco.beta = x;
        }
        if let Some([lo, hi]) = self.tau {
            cfg.aco.tau_min = lo;
            cfg.aco.tau_max = hi;
        }
        if let Some(x) = self.deposit_q {
            cfg.aco.deposit_q = x;
        }
        if let Some(r) = self.restarts {
            cfg.best.restarts = r;
        }
        if let Some(k) = self.kicks {
            cfg.best.kicks = k;
        }
        cfg.validate()
            .map_err(|e| anyhow::anyhow!("invalid plan options: {e}"))?;
        Ok(cfg)
    }
}
