//! The ground station in a real browser: `guard serve --twin` driven in
//! headless Chromium (Debian's, through Playwright for Python) as an
//! operator would, by `scripts/check/station_browser.py`: the drone's marker
//! moves, a deer is detected, "return home" without the token is refused
//! and with it brings the drone back (the event log says so), the page
//! fetches nothing from beyond the station and its content security
//! policy blocks nothing the page does. Then the same over HTTPS, with
//! Chromium trusting only the station's pinned key, and a plain-HTTP
//! request to the TLS port refused.
//!
//! Needs Playwright in .venv and /usr/bin/chromium (scripts/setup.sh
//! installs both); skips, saying so, without them, unless
//! GUARD_REQUIRE_BROWSER is set (scripts/test.sh sets it).

mod common;

#[test]
fn the_station_page_shows_the_night_and_obeys_only_the_token() {
    let Some(py) = common::venv_python("playwright", "GUARD_REQUIRE_BROWSER") else {
        return;
    };
    if !std::path::Path::new("/usr/bin/chromium").exists() {
        assert!(
            std::env::var("GUARD_REQUIRE_BROWSER").is_err(),
            "GUARD_REQUIRE_BROWSER is set but /usr/bin/chromium is missing: run scripts/setup.sh"
        );
        eprintln!("skipped: no /usr/bin/chromium (scripts/setup.sh installs it)");
        return;
    }
    let dir = common::tempdir("station-browser");
    for tls in [false, true] {
        let sub = dir.join(if tls { "tls" } else { "plain" });
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let mut cmd = std::process::Command::new(&py);
        cmd.arg(root.join("scripts/check/station_browser.py"))
            .arg("--guard")
            .arg(common::guard_bin())
            .arg("--farm")
            .arg(common::fixture("farms/guard-paper.geojson"))
            .arg("--out")
            .arg(sub.join("out"))
            .arg("--shots")
            .arg(sub.join("shots"));
        if tls {
            cmd.arg("--tls");
        }
        if std::env::var("GUARD_REQUIRE_RENDER").is_ok() {
            cmd.arg("--require-image");
        }
        let out = cmd.output().expect("python runs");
        let text = format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(
            out.status.success(),
            "the station check (tls {tls}) failed:\n{text}"
        );
        assert!(text.contains("station check passed"), "{text}");
        if tls {
            assert!(text.contains("plain HTTP to the TLS port: 400"), "{text}");
        }
        let prefix = if tls { "station-tls-" } else { "station-" };
        for shot in ["live.png", "deer.png", "docked.png"] {
            let p = sub.join("shots").join(format!("{prefix}{shot}"));
            assert!(
                std::fs::metadata(&p).is_ok_and(|m| m.len() > 10_000),
                "no screenshot {}",
                p.display()
            );
        }
    }
}
