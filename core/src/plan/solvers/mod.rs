//! Tour solvers: each turns a [`Problem`] (a station and its waypoints on a
//! costed graph) into a visiting order.
//!
//! * [`back_and_forth`]: the paper's boustrophedon baseline.
//! * [`aco`]: Ant System and Max-Min Ant System, faithful to the paper.
//! * [`best`]: GUARD's own solver, iterated turn-aware local search.
//!
//! Every solver returns a complete order (every waypoint once); solvers never
//! check flyability themselves, the [`super::routes::Routes`] graph only holds
//! safe legs.

pub mod aco;
pub mod back_and_forth;
pub mod best;
pub mod local_search;

use super::costs::Costs;
use rand_core::Rng;
use serde::{Deserialize, Serialize};

/// One drone's routing problem.
pub struct Problem<'a> {
    /// Costs on the graph.
    pub costs: &'a Costs<'a>,
    /// Node of the station the tour starts and ends at.
    pub station: usize,
    /// Nodes to visit.
    pub waypoints: Vec<usize>,
    /// Grid (row, column) of each waypoint, aligned with `waypoints`.
    pub grid: Vec<(i64, i64)>,
}

/// Which solver.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SolverKind {
    /// Boustrophedon baseline.
    BackAndForth,
    /// Ant System.
    As,
    /// Max-Min Ant System.
    Mmas,
    /// GUARD's iterated local search.
    Best,
}

impl SolverKind {
    /// The name used on the command line and in plans.
    pub fn name(self) -> &'static str {
        match self {
            SolverKind::BackAndForth => "back-and-forth",
            SolverKind::As => "as",
            SolverKind::Mmas => "mmas",
            SolverKind::Best => "best",
        }
    }

    /// Parses a command-line name.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "back-and-forth" | "boustrophedon" => Some(SolverKind::BackAndForth),
            "as" => Some(SolverKind::As),
            "mmas" => Some(SolverKind::Mmas),
            "best" => Some(SolverKind::Best),
            _ => None,
        }
    }
}

/// Uniform draw in [0, 1).
pub(crate) fn uniform(rng: &mut impl Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Uniform draw in 0..n (n > 0).
pub(crate) fn below(rng: &mut impl Rng, n: usize) -> usize {
    ((rng.next_u64() as u128 * n as u128) >> 64) as usize
}
