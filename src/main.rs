//! `guard`: GUARD's command-line program.
//!
//! It reads files, parses arguments, calls the pure core and writes
//! results; all decisions are the core's. Errors name the file and what is
//! wrong; nothing here panics on bad input.

mod cli;
mod closed_loop;
mod clutter_file;
mod compare;
mod detect_cmd;
mod doctor_cmd;
mod eval_cmd;
mod files;
mod fly_cmd;
mod jpeg;
mod plan_cmd;
mod plan_opts;
mod render_cmd;
mod replay_cmd;
mod run_cmd;
mod runtime_dir;
mod season_cmd;
mod serve_cmd;
mod service_config;
mod sim_camera;
mod sim_patrol;
mod sim_world;
mod station;
mod svg;
mod tag_cmd;
mod twin_camera;
mod twin_record;

fn main() -> std::process::ExitCode {
    runtime_dir::ensure();
    let args = cli::parse();
    match cli::run(args) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => match e.downcast_ref::<fly_cmd::Stopped>() {
            Some(s) => {
                eprintln!("guard fly stopped: {s}");
                std::process::ExitCode::from(s.code)
            }
            None => {
                eprintln!("error: {e:#}");
                std::process::ExitCode::from(2)
            }
        },
    }
}
