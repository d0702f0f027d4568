//! The back-and-forth (boustrophedon) baseline, as in the paper: sweep the
//! grid line by line, alternating direction.
//!
//! Both grid orientations (rows and columns) and all four starting corners
//! are tried and the cheapest tour under the energy model is kept; dropped
//! waypoints are simply skipped. Blocked legs are flown as the graph's safe
//! detours, so the baseline is as flyable as any other tour.

use super::Problem;
use std::collections::BTreeMap;

/// The cheapest serpentine order.
pub fn solve(p: &Problem) -> Vec<usize> {
    let mut best: Option<(f64, Vec<usize>)> = None;
    for by_rows in [true, false] {
        for first_line_low in [true, false] {
            for first_dir_up in [true, false] {
                let order = serpentine(p, by_rows, first_line_low, first_dir_up);
                let e = p.costs.tour_kj(p.station, &order);
                if best.as_ref().is_none_or(|(b, _)| e < *b) {
                    best = Some((e, order));
                }
            }
        }
    }
    best.map(|(_, o)| o).unwrap_or_default()
}

/// One serpentine: lines of the grid (rows or columns), in order.
pub fn serpentine(
    p: &Problem,
    by_rows: bool,
    first_line_low: bool,
    first_dir_up: bool,
) -> Vec<usize> {
    let mut lines: BTreeMap<i64, Vec<(i64, usize)>> = BTreeMap::new();
    for (w, (row, col)) in p.waypoints.iter().zip(&p.grid) {
        let (line, along) = if by_rows { (*row, *col) } else { (*col, *row) };
        lines.entry(line).or_default().push((along, *w));
    }
    let mut keys: Vec<i64> = lines.keys().copied().collect();
    if !first_line_low {
        keys.reverse();
    }
    let mut order = Vec::with_capacity(p.waypoints.len());
    let mut up = first_dir_up;
    for k in keys {
        let mut line = lines.remove(&k).unwrap_or_default();
        line.sort();
        if !up {
            line.reverse();
        }
        order.extend(line.into_iter().map(|(_, w)| w));
        up = !up;
    }
    order
}
