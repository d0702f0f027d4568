//! What the benchmarks share: the paper's farm from its fixture.

use guard_core::farm::Farm;
use guard_core::farm::geojson::parse_farm;

/// The paper's farm, read from `fixtures/farms/guard-paper.geojson`.
pub fn paper_farm() -> Farm {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fixtures/farms/guard-paper.geojson"
    ))
    .expect("paper farm fixture");
    parse_farm(&text).expect("valid fixture")
}
