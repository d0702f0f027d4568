# Sourced by evaluate_model.sh and choose_input_size.sh: renders the
# evaluation sets once (none of them used in training) into out/datasets.
# The training render's validation split and the paper's farm seed 3
# (calibration) are for choices; Creek Bend seed 2 in every light and
# seed 4 at night (another farm, seed and light mix) are held out, and so is
# Creek Bend seed 2 from low cameras (the ground and a low drone).
g=./target/release/guard
cargo build --release --quiet
render() { [ -f "out/datasets/$1/data.yaml" ] || $g render dataset --farm "fixtures/farms/$2.geojson" --n "$3" --seed "$4" --light "$5" --out "out/datasets/$1" "${@:6}" >/dev/null; }
render train-paper-s1 guard-paper 1200 1 day,dusk,night
render heldout-creek-s2 creek-bend 300 2 day,dusk,night
render heldout-creek-s4-night creek-bend 150 4 night
render calib-paper-s3 guard-paper 400 3 day,dusk,night
render heldout-creek-low-s2 creek-bend 300 2 day,dusk,night --view ground,oblique --hfov-deg 60 --size 512
