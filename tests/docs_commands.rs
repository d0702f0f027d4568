//! Every command in the README and the guides (`docs/*.md`) that a fresh
//! clone can run, runs: the `sh` code blocks are read in order and their
//! commands run one after another, as a reader would type them, in a
//! scratch folder per page (with the repository's `fixtures/`, `scripts/`
//! and `.venv/` linked in, so what they write lands in the scratch
//! folder's `out/`).
//!
//! A block that needs what a fresh clone lacks (a drone, PX4 SITL, the
//! training environment, the real photographs, hours of CPU) is marked by
//! the line before its fence: `<!-- commands: not run: REASON -->`. Its
//! `guard` commands are still parsed (`GUARD_CHECK_ARGS=1`: the flags must
//! exist and their values parse), and every `scripts/` file it names must
//! exist.
//!
//! `./target/release/guard`, `$g` and `cargo run --release --` are the
//! `guard` under test; `cargo build` is the build this test stands on, and
//! `scripts/test.sh` is the suite this test is part of (and
//! `scripts/setup.sh` what it ran first). A trailing `&` runs a command in
//! the background until its block ends, or until `kill $NAME` where it
//! ends `& NAME=$!`. Leading `NAME=VALUE` words set the command's
//! environment. The Python
//! commands need `.venv` (scripts/setup.sh); without it they are skipped,
//! saying so, unless GUARD_REQUIRE_PYMAVLINK is set. UDP port 14540 in a
//! command (PX4's offboard link, which the docs use for the test vehicle)
//! becomes a free port, the same for the whole run, so that a PX4 SITL on
//! the same machine does not clash with it.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

/// The marker that keeps a block from running.
const NOT_RUN: &str = "<!-- commands: not run:";

/// A shell code block of a page.
struct Block {
    /// The page and the line of its opening fence.
    at: String,
    /// Why it is not run, when it is marked.
    not_run: Option<String>,
    /// Its commands, with continuation lines joined and comments dropped.
    commands: Vec<String>,
}

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The `sh` and `bash` blocks of a Markdown page.
fn blocks(page: &Path) -> Vec<Block> {
    let text = std::fs::read_to_string(page).expect("page is readable");
    let name = page
        .strip_prefix(repo())
        .unwrap_or(page)
        .display()
        .to_string();
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < lines.len() {
        let fence = lines[i].trim_start();
        if !(fence == "```sh" || fence == "```bash") {
            i += 1;
            continue;
        }
        let not_run = (i > 0)
            .then(|| lines[i - 1].trim())
            .and_then(|l| l.strip_prefix(NOT_RUN))
            .map(|r| r.trim_end_matches("-->").trim().to_string());
        let at = format!("{name}:{}", i + 1);
        let mut commands = Vec::new();
        let mut pending = String::new();
        i += 1;
        while i < lines.len() && !lines[i].trim_start().starts_with("```") {
            let line = strip_comment(lines[i]);
            let line = line.trim();
            if let Some(head) = line.strip_suffix('\\') {
                pending.push_str(head.trim());
                pending.push(' ');
            } else {
                pending.push_str(line);
                if !pending.trim().is_empty() {
                    commands.push(pending.trim().to_string());
                }
                pending.clear();
            }
            i += 1;
        }
        out.push(Block {
            at,
            not_run,
            commands,
        });
        i += 1;
    }
    out
}

/// A line without its `# comment` (a `#` at the start or after a space,
/// outside quotes).
fn strip_comment(line: &str) -> String {
    let mut quote = None;
    let mut prev = ' ';
    for (k, c) in line.char_indices() {
        match quote {
            Some(q) if c == q => quote = None,
            Some(_) => {}
            None if c == '"' || c == '\'' => quote = Some(c),
            None if c == '#' && prev.is_whitespace() => return line[..k].to_string(),
            None => {}
        }
        prev = c;
    }
    line.to_string()
}

/// Shell words: splits on spaces outside quotes and drops the quotes.
fn words(command: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quote = None;
    let mut any = false;
    for c in command.chars() {
        match quote {
            Some(q) if c == q => quote = None,
            Some(_) => cur.push(c),
            None if c == '"' || c == '\'' => {
                quote = Some(c);
                any = true;
            }
            None if c.is_whitespace() => {
                if any || !cur.is_empty() {
                    out.push(std::mem::take(&mut cur));
                }
                any = false;
            }
            None => cur.push(c),
        }
    }
    if any || !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// What a command is, once its words are read.
enum Kind {
    /// `guard` with these arguments.
    Guard(Vec<String>),
    /// The project's Python with a script and its arguments.
    Python(Vec<String>),
    /// A script of `scripts/` run directly.
    Script(Vec<String>),
    /// Nothing to run: the build this test stands on (`cargo build`), or
    /// this suite (`scripts/test.sh`).
    Given,
    /// A shell variable set.
    Set(String, String),
    /// `kill $NAME`: stop a background command.
    Kill(String),
    /// Anything else (only allowed in marked blocks).
    Other,
}

/// The free UDP port that stands for 14540 in this run.
fn link_port() -> &'static str {
    static PORT: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    PORT.get_or_init(|| {
        std::net::UdpSocket::bind("127.0.0.1:0")
            .and_then(|s| s.local_addr())
            .map(|a| a.port().to_string())
            .expect("a free port")
    })
}

fn kind(ws: &[String], vars: &BTreeMap<String, String>) -> Kind {
    let ws: Vec<String> = ws
        .iter()
        .map(|w| {
            let mut w = w.clone();
            for (k, v) in vars {
                w = w.replace(&format!("${k}"), v);
            }
            w.replace("14540", link_port())
        })
        .collect();
    let Some(first) = ws.first() else {
        return Kind::Other;
    };
    if ws.len() == 1
        && let Some((k, v)) = assignment(first)
    {
        return Kind::Set(k, v);
    }
    match first.as_str() {
        "./target/release/guard" | "guard" => Kind::Guard(ws[1..].to_vec()),
        "cargo" if ws.get(1).is_some_and(|w| w == "build") => Kind::Given,
        "cargo" if ws[1..].starts_with(&["run".into(), "--release".into(), "--".into()]) => {
            Kind::Guard(ws[4..].to_vec())
        }
        "scripts/test.sh" | "scripts/setup.sh" => Kind::Given,
        "kill" if ws.len() == 2 => Kind::Kill(ws[1].trim_start_matches('$').to_string()),
        ".venv/bin/python" | "python3" => Kind::Python(ws[1..].to_vec()),
        s if s.starts_with("scripts/") => Kind::Script(ws),
        _ => Kind::Other,
    }
}

/// The `scripts/` files a command names.
fn scripts_named(ws: &[String]) -> Vec<String> {
    ws.iter()
        .filter(|w| w.starts_with("scripts/"))
        .cloned()
        .collect()
}

/// A scratch folder for one page, with the repository's inputs linked in.
fn scratch(page: &str) -> PathBuf {
    let dir = common::tempdir(&format!("docs-{}", page.replace(['/', '.'], "-")));
    for name in ["fixtures", "scripts", ".venv"] {
        let target = repo().join(name);
        if target.exists() {
            std::os::unix::fs::symlink(&target, dir.join(name)).expect("link");
        }
    }
    dir
}

/// What a command line says beside the command: its environment, a
/// `> FILE` redirect, and whether it runs in the background (and the name
/// its pid is kept under, for `& NAME=$!`).
struct Around {
    env: Vec<(String, String)>,
    stdout: Option<String>,
    background: Option<Option<String>>,
}

/// Whether a word is `NAME=VALUE`.
fn assignment(w: &str) -> Option<(String, String)> {
    let (k, v) = w.split_once('=')?;
    (!k.is_empty() && k.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'))
        .then(|| (k.to_string(), v.to_string()))
}

/// Splits off leading `NAME=VALUE` words (when a command follows), a
/// `> FILE` redirect and a trailing `&` (or `& NAME=$!`).
fn redirects(mut ws: Vec<String>) -> (Vec<String>, Around) {
    let mut background = None;
    if ws.len() >= 2
        && ws[ws.len() - 2] == "&"
        && let Some((name, v)) = assignment(&ws[ws.len() - 1])
        && v == "$!"
    {
        background = Some(Some(name));
        ws.truncate(ws.len() - 2);
    } else if ws.last().is_some_and(|w| w == "&") {
        background = Some(None);
        ws.pop();
    }
    let mut env = Vec::new();
    while ws.len() > 1
        && let Some(kv) = assignment(&ws[0])
    {
        env.push(kv);
        ws.remove(0);
    }
    let mut stdout = None;
    if let Some(k) = ws.iter().position(|w| w == ">") {
        stdout = ws.get(k + 1).cloned();
        ws.truncate(k);
    }
    (
        ws,
        Around {
            env,
            stdout,
            background,
        },
    )
}

fn have_venv() -> bool {
    if repo().join(".venv/bin/python").exists() {
        return true;
    }
    assert!(
        std::env::var("GUARD_REQUIRE_PYMAVLINK").is_err(),
        "GUARD_REQUIRE_PYMAVLINK is set but .venv is missing (scripts/setup.sh)"
    );
    false
}

/// Runs one page's blocks; returns what failed.
fn run_page(page: &Path) -> Vec<String> {
    let name = page
        .strip_prefix(repo())
        .unwrap_or(page)
        .display()
        .to_string();
    let dir = scratch(&name);
    let mut fails = Vec::new();
    let mut vars = BTreeMap::new();
    for b in blocks(page) {
        let mut background: Vec<(Option<String>, Child)> = Vec::new();
        for c in &b.commands {
            let (ws, around) = redirects(words(c));
            let k = kind(&ws, &vars);
            if let Some(why) = &b.not_run {
                for s in scripts_named(&ws) {
                    if !repo().join(&s).is_file() {
                        fails.push(format!("{}: `{c}` names {s}, which does not exist", b.at));
                    }
                }
                if let Kind::Guard(args) = &k {
                    let out = Command::new(common::guard_bin())
                        .args(args)
                        .current_dir(&dir)
                        .env("GUARD_CHECK_ARGS", "1")
                        .output()
                        .expect("guard runs");
                    if !out.status.success() {
                        fails.push(format!(
                            "{}: `{c}` (not run: {why}) does not parse: {}",
                            b.at,
                            String::from_utf8_lossy(&out.stderr)
                        ));
                    }
                }
                if let Kind::Set(k, v) = k {
                    vars.insert(k, v);
                }
                continue;
            }
            let mut cmd = match k {
                Kind::Set(k, v) => {
                    vars.insert(k, v);
                    continue;
                }
                Kind::Given => continue,
                Kind::Kill(name) => {
                    match background
                        .iter()
                        .position(|(n, _)| n.as_deref() == Some(name.as_str()))
                    {
                        Some(k) => {
                            let (_, mut child) = background.remove(k);
                            let _ = child.kill();
                            let _ = child.wait();
                        }
                        None => fails.push(format!(
                            "{}: `{c}`: no background command was kept as ${name}",
                            b.at
                        )),
                    }
                    continue;
                }
                Kind::Guard(args) => {
                    let mut cmd = Command::new(common::guard_bin());
                    cmd.args(args);
                    cmd
                }
                Kind::Python(args) => {
                    if !have_venv() {
                        eprintln!("skipped {}: `{c}` needs .venv (scripts/setup.sh)", b.at);
                        continue;
                    }
                    let mut cmd = Command::new(repo().join(".venv/bin/python"));
                    cmd.args(args);
                    cmd
                }
                Kind::Script(ws) => {
                    let mut cmd = Command::new(dir.join(&ws[0]));
                    cmd.args(&ws[1..]);
                    cmd
                }
                Kind::Other => {
                    fails.push(format!(
                        "{}: `{c}`: not a command this test can run; mark the block `{NOT_RUN} REASON -->`",
                        b.at
                    ));
                    continue;
                }
            };
            cmd.current_dir(&dir).stdin(Stdio::null());
            cmd.envs(around.env.iter().map(|(k, v)| (k, v)));
            if let Some(name) = around.background {
                cmd.stdout(Stdio::null()).stderr(Stdio::null());
                background.push((name, cmd.spawn().expect("background command starts")));
                // Give a server a moment to listen.
                std::thread::sleep(std::time::Duration::from_millis(700));
                continue;
            }
            let started = std::time::Instant::now();
            let out = cmd.output().expect("command runs");
            eprintln!("{} ({:.1} s): `{c}`", b.at, started.elapsed().as_secs_f64());
            if let Some(file) = around.stdout {
                std::fs::write(dir.join(file), &out.stdout).expect("write redirect");
            }
            if !out.status.success() {
                fails.push(format!(
                    "{}: `{c}` failed ({}): {}",
                    b.at,
                    out.status,
                    String::from_utf8_lossy(&out.stderr)
                ));
            }
        }
        for (_, mut child) in background {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
    fails
}

/// The README and every guide.
fn pages() -> Vec<PathBuf> {
    let mut pages = vec![repo().join("README.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(repo().join("docs"))
        .expect("docs/")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    docs.sort();
    pages.extend(docs);
    pages
}

/// The relative link targets of a page's Markdown links and images (no
/// web address, no in-page anchor), each with its line, the `#anchor` cut.
fn relative_links(text: &str) -> Vec<(usize, String)> {
    let mut links = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let mut rest = line;
        while let Some(i) = rest.find("](") {
            rest = &rest[i + 2..];
            let Some(end) = rest.find(')') else { break };
            let target = rest[..end].split('#').next().unwrap_or("").trim();
            let web = target.contains("://") || target.starts_with("mailto:");
            if !target.is_empty() && !web && !target.contains(' ') {
                links.push((n + 1, target.to_string()));
            }
            rest = &rest[end..];
        }
    }
    links
}

#[test]
fn every_relative_link_in_the_docs_resolves() {
    let mut broken = Vec::new();
    for page in pages() {
        let text = std::fs::read_to_string(&page).expect("page");
        let dir = page.parent().expect("page's folder");
        for (line, target) in relative_links(&text) {
            if !dir.join(&target).exists() {
                let name = page
                    .strip_prefix(repo())
                    .unwrap_or(&page)
                    .display()
                    .to_string();
                broken.push(format!(
                    "{name}:{line}: {target} (resolved from {name}'s folder) does not exist"
                ));
            }
        }
    }
    assert!(broken.is_empty(), "{}", broken.join("\n"));
}

#[test]
fn the_link_reader_finds_relative_targets_only() {
    let text =
        "see [a](docs/a.md#x) and ![b](../b.svg)\n[web](https://x.org/y) [here](#top) [c](c.md)";
    let got: Vec<(usize, String)> = relative_links(text);
    let want = [(1, "docs/a.md"), (1, "../b.svg"), (2, "c.md")];
    assert_eq!(got, want.map(|(n, t)| (n, t.to_string())).to_vec());
}

#[test]
fn every_documented_command_runs_or_is_marked() {
    let mut fails = Vec::new();
    let mut ran = 0;
    for page in pages() {
        ran += blocks(&page).iter().filter(|b| b.not_run.is_none()).count();
        fails.extend(run_page(&page));
    }
    assert!(ran >= 5, "only {ran} blocks to run: is the reader broken?");
    assert!(fails.is_empty(), "{}", fails.join("\n\n"));
}

#[test]
fn the_reader_splits_blocks_words_and_comments() {
    let dir = common::tempdir("docs-reader");
    let page = dir.join("p.md");
    std::fs::write(
        &page,
        "text\n```sh\n# a comment\ng=./target/release/guard   # the binary\n$g plan \"a b.geojson\" \\\n  --drones 2\n```\n\n<!-- commands: not run: needs a drone -->\n```sh\n$g fly --link x &\n```\n",
    )
    .expect("write");
    let b = blocks(&page);
    assert_eq!(b.len(), 2);
    assert_eq!(
        b[0].commands,
        vec![
            "g=./target/release/guard",
            "$g plan \"a b.geojson\" --drones 2"
        ]
    );
    assert_eq!(b[0].not_run, None);
    assert_eq!(b[1].not_run.as_deref(), Some("needs a drone"));
    assert_eq!(words(&b[0].commands[1])[2], "a b.geojson");
    let (ws, around) = redirects(words(&b[1].commands[0]));
    assert!(around.background == Some(None) && ws.len() == 4);
    let vars = BTreeMap::from([("g".to_string(), "./target/release/guard".to_string())]);
    assert!(matches!(kind(&ws, &vars), Kind::Guard(a) if a[0] == "fly"));
    // An environment before the command, a background pid kept by name.
    let (ws, around) = redirects(words("TOKEN=abc X=1 $g serve --twin & srv=$!"));
    assert_eq!(ws, ["$g", "serve", "--twin"]);
    assert_eq!(
        around.env,
        [("TOKEN".into(), "abc".into()), ("X".into(), "1".into())]
    );
    assert_eq!(around.background, Some(Some("srv".to_string())));
    assert!(matches!(kind(&words("kill $srv"), &vars), Kind::Kill(n) if n == "srv"));
    assert!(matches!(kind(&ws, &vars), Kind::Guard(a) if a[0] == "serve"));
    assert_eq!(strip_comment("a '#x' # y"), "a '#x' ");
}
