//! Broken farm maps get clear errors that name the feature and the problem;
//! none of them panics.

use guard_core::farm::geojson::parse_farm;

const BOUNDARY: &str = r#"{"type":"Feature","properties":{"role":"boundary","name":"field"},"geometry":{"type":"Polygon","coordinates":[[[-92.818,44.854],[-92.815,44.854],[-92.815,44.856],[-92.818,44.856],[-92.818,44.854]]]}}"#;
const STATION: &str = r#"{"type":"Feature","properties":{"role":"station","id":"S1"},"geometry":{"type":"Point","coordinates":[-92.8165,44.855]}}"#;

fn map(features: &[&str]) -> String {
    format!(
        r#"{{"type":"FeatureCollection","features":[{}]}}"#,
        features.join(",")
    )
}

fn err(text: &str) -> String {
    match parse_farm(text) {
        Ok(_) => panic!("accepted a broken map: {text}"),
        Err(e) => e.to_string(),
    }
}

fn assert_mentions(msg: &str, words: &[&str]) {
    for w in words {
        assert!(msg.contains(w), "error '{msg}' should mention '{w}'");
    }
}

#[test]
fn a_good_map_parses() {
    let f = parse_farm(&map(&[BOUNDARY, STATION])).expect("valid");
    assert_eq!(f.stations.len(), 1);
    assert!((f.boundary.area_m2() - 236.0 * 222.0).abs() / (236.0 * 222.0) < 0.01);
}

#[test]
fn not_json_names_the_position() {
    assert_mentions(
        &err("{\"type\": \"FeatureCollection\", \"features\": [}"),
        &["not valid JSON", "line 1"],
    );
    assert_mentions(
        &err(&map(&[BOUNDARY, STATION]).replace("-92.8165", "NaN")),
        &["not valid JSON"],
    );
}

#[test]
fn not_a_feature_collection() {
    assert_mentions(&err(r#"{"type":"Feature"}"#), &["FeatureCollection"]);
}

#[test]
fn unclosed_ring() {
    let b = BOUNDARY.replace(",[-92.818,44.854]]]", "]]");
    assert_mentions(
        &err(&map(&[&b, STATION])),
        &["feature #0", "boundary", "not closed"],
    );
}

#[test]
fn self_intersecting_ring() {
    let bow = r#"{"type":"Feature","properties":{"role":"boundary"},"geometry":{"type":"Polygon","coordinates":[[[-92.818,44.854],[-92.815,44.856],[-92.815,44.854],[-92.818,44.856],[-92.818,44.854]]]}}"#;
    assert_mentions(&err(&map(&[bow, STATION])), &["boundary", "crosses itself"]);
}

#[test]
fn out_of_range_and_wrong_type_coordinates() {
    let b = BOUNDARY.replace("[-92.815,44.854]", "[-192.815,44.854]");
    assert_mentions(
        &err(&map(&[&b, STATION])),
        &["feature #0", "-192.815", "longitude"],
    );
    let s = STATION.replace("44.855", "\"44.855\"");
    assert_mentions(
        &err(&map(&[BOUNDARY, &s])),
        &["feature #1", "station", "not a number"],
    );
    let far = STATION.replace("-92.8165,44.855", "-80.0,44.855");
    assert_mentions(
        &err(&map(&[BOUNDARY, &far])),
        &["feature #1", "km from the farm"],
    );
}

#[test]
fn station_problems() {
    assert_mentions(
        &err(&map(&[BOUNDARY])),
        &["no feature with role \"station\""],
    );
    let outside = STATION.replace("-92.8165,44.855", "-92.8195,44.855");
    assert_mentions(
        &err(&map(&[BOUNDARY, &outside])),
        &["station 'S1'", "outside the boundary"],
    );
    let shed = r#"{"type":"Feature","properties":{"role":"obstacle","name":"shed","kind":"building","height_m":4},"geometry":{"type":"Point","coordinates":[-92.8165,44.855]}}"#;
    assert_mentions(
        &err(&map(&[
            BOUNDARY,
            STATION,
            &shed
                .replace("}}", ",\"radius_m\":5}}")
                .replacen(",\"radius_m\":5}}", "}}", 1),
        ])),
        &["radius_m"],
    );
    let shed_r = shed.replace("\"height_m\":4", "\"height_m\":4,\"radius_m\":5");
    assert_mentions(
        &err(&map(&[BOUNDARY, STATION, &shed_r])),
        &["station 'S1'", "inside obstacle 'shed'"],
    );
    assert_mentions(
        &err(&map(&[BOUNDARY, STATION, STATION])),
        &["'S1'", "used twice"],
    );
}

#[test]
fn unknown_or_missing_role_and_kind() {
    let odd = STATION.replace("\"station\"", "\"silo\"");
    assert_mentions(
        &err(&map(&[BOUNDARY, &odd])),
        &["feature #1", "unknown role \"silo\""],
    );
    let none = STATION.replace("\"role\":\"station\",", "");
    assert_mentions(
        &err(&map(&[BOUNDARY, &none])),
        &["feature #1", "no properties.role"],
    );
    let rock = r#"{"type":"Feature","properties":{"role":"obstacle","kind":"rock","height_m":2,"radius_m":1},"geometry":{"type":"Point","coordinates":[-92.817,44.855]}}"#;
    assert_mentions(
        &err(&map(&[BOUNDARY, STATION, rock])),
        &["unknown obstacle kind \"rock\""],
    );
    let tall = rock.replace(
        "\"kind\":\"rock\",\"height_m\":2",
        "\"kind\":\"tree\",\"height_m\":-3",
    );
    assert_mentions(
        &err(&map(&[BOUNDARY, STATION, &tall])),
        &["height_m must be a positive number"],
    );
}

#[test]
fn boundary_count_and_area() {
    assert_mentions(
        &err(&map(&[STATION])),
        &["exactly one", "boundary", "has 0"],
    );
    assert_mentions(&err(&map(&[BOUNDARY, BOUNDARY, STATION])), &["has 2"]);
    let tiny = r#"{"type":"Feature","properties":{"role":"boundary"},"geometry":{"type":"Polygon","coordinates":[[[-92.818,44.854],[-92.818001,44.854],[-92.818001,44.854001],[-92.818,44.854001],[-92.818,44.854]]]}}"#;
    assert_mentions(&err(&map(&[tiny, STATION])), &["m^2"]);
    let huge = r#"{"type":"Feature","properties":{"role":"boundary"},"geometry":{"type":"Polygon","coordinates":[[[-92.9,44.8],[-92.7,44.8],[-92.7,44.95],[-92.9,44.95],[-92.9,44.8]]]}}"#;
    assert_mentions(&err(&map(&[huge, STATION])), &["accepted is", "m^2"]);
}
