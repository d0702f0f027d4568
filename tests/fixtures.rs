//! The farm fixtures are exactly their definitions: reading each GeoJSON
//! file gives back the local-metre farm it was written from (to 1 mm).
//! `GUARD_REGENERATE=1 cargo test --test fixtures` rewrites them.

mod common;

use guard_core::farm::Farm;
use guard_core::farm::geojson::{farm_to_geojson, parse_farm};

fn check(def: Farm, rel: &str) {
    let path = common::fixture(rel);
    if std::env::var("GUARD_REGENERATE").is_ok() {
        let text = serde_json::to_string_pretty(&farm_to_geojson(&def)).expect("serialise") + "\n";
        std::fs::write(&path, text).expect("write fixture");
    }
    let read = parse_farm(&std::fs::read_to_string(&path).expect("fixture exists"))
        .expect("fixture parses");
    assert_eq!(read.name, def.name);
    assert_eq!(read.stations.len(), def.stations.len());
    assert_eq!(read.obstacles.len(), def.obstacles.len());
    let close = |a: glam::DVec2, b: glam::DVec2| (a - b).length() < 1e-3;
    for (a, b) in read.boundary.outer.iter().zip(&def.boundary.outer) {
        assert!(close(*a, *b), "boundary {a} vs {b}");
    }
    for (a, b) in read.stations.iter().zip(&def.stations) {
        assert_eq!(a.id, b.id);
        assert!(
            close(a.position, b.position),
            "station {} {} vs {}",
            a.id,
            a.position,
            b.position
        );
    }
    for (a, b) in read.obstacles.iter().zip(&def.obstacles) {
        assert_eq!(a.name, b.name);
        assert_eq!(a.height_m, b.height_m);
        let (pa, pb) = (a.footprint.outline(), b.footprint.outline());
        assert!(
            pa.iter().zip(&pb).all(|(x, y)| close(*x, *y)),
            "obstacle {}",
            a.name
        );
    }
}

#[test]
fn paper_farm_fixture_is_the_papers_farm() {
    check(common::paper_farm(), "farms/guard-paper.geojson");
}

#[test]
fn creek_farm_fixture_matches_its_definition() {
    check(common::creek_farm(), "farms/creek-bend.geojson");
}
