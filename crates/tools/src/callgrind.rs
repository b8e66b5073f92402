//! Instruction counts with valgrind's callgrind: a cost that does not swing
//! with the machine's load (issue #15, item 1).
//!
//! [`inclusive`] reads callgrind's output format (the file
//! `--callgrind-out-file` names) and sums the inclusive cost of the functions
//! a predicate selects: their own cost lines plus the cost of every call they
//! make, calls among the selected functions counted once. [`run`] runs a
//! program under `valgrind --tool=callgrind` and reads that figure back.
//! Where valgrind is missing, [`valgrind_version`] says so and how to
//! install it; `lamina bench` then prints that message in place of the table.

use std::collections::HashMap;
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// How to install valgrind, for the message printed where it is missing.
pub const INSTALL_HINT: &str =
    "install it with `sudo apt-get install valgrind` (Debian/Ubuntu; scripts/install-valgrind.sh does that), \
     or set LAMINA_VALGRIND to its path";

/// The valgrind program: `$LAMINA_VALGRIND` if set, else `valgrind` on the PATH.
pub fn valgrind_program() -> PathBuf {
    std::env::var_os("LAMINA_VALGRIND").map(PathBuf::from).unwrap_or_else(|| PathBuf::from("valgrind"))
}

/// `valgrind --version` ("valgrind-3.19.0"), or the message that valgrind is
/// missing (or does not run) and how to install it.
pub fn valgrind_version(program: &Path) -> Result<String, String> {
    match Command::new(program).arg("--version").output() {
        Ok(o) if o.status.success() => Ok(String::from_utf8_lossy(&o.stdout).trim().to_string()),
        Ok(o) => Err(format!(
            "valgrind ({}) does not run ({}): {}; {INSTALL_HINT}",
            program.display(),
            o.status,
            String::from_utf8_lossy(&o.stderr).trim()
        )),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            Err(format!("valgrind not found ({}); {INSTALL_HINT}", program.display()))
        }
        Err(e) => Err(format!("valgrind ({}) cannot be run: {e}; {INSTALL_HINT}", program.display())),
    }
}

/// The inclusive cost of the selected functions in one callgrind profile.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Inclusive {
    /// The event counted (the first of `events:` unless asked otherwise).
    pub event: String,
    /// Inclusive cost of the selected functions (their own lines and their
    /// calls to functions outside the selection).
    pub inclusive: u64,
    /// Calls into the selected functions from outside the selection.
    pub calls: u64,
    /// The selected functions' own cost lines alone (their inclusive cost
    /// less that of the calls they make outside the selection).
    pub own: u64,
    /// The whole profile's cost of the event (`summary:`, else the sum of
    /// the parts' `totals:`).
    pub total: u64,
    /// The selected functions' names as callgrind wrote them.
    pub functions: Vec<String>,
}

/// Read a callgrind profile (its format: valgrind's "Callgrind Format
/// Specification") and sum the inclusive cost of event `event` (None: the
/// first listed) of every function whose name `selected` accepts. Handles
/// name compression (`fn=(id) name`, then `fn=(id)`), relative and repeated
/// positions (`+n`, `-n`, `*`), any number of position columns, omitted
/// trailing event columns, and several parts in one file. An error when no
/// function is selected or the text is not a profile.
pub fn inclusive(text: &str, event: Option<&str>, selected: &dyn Fn(&str) -> bool) -> Result<Inclusive, String> {
    let mut names: HashMap<String, String> = HashMap::new();
    // A function's name from `(id) name`, `(id)` or `name`.
    let mut name = |spec: &str| -> String {
        let spec = spec.trim();
        if let Some(rest) = spec.strip_prefix('(') {
            if let Some(close) = rest.find(')') {
                let id = &rest[..close];
                let tail = rest[close + 1..].trim();
                if tail.is_empty() {
                    return names.get(id).cloned().unwrap_or_else(|| format!("({id})"));
                }
                names.insert(id.to_string(), tail.to_string());
                return tail.to_string();
            }
        }
        spec.to_string()
    };
    let mut out = Inclusive::default();
    let mut positions = 1usize;
    let mut column: Option<usize> = None;
    let mut summary: Option<u64> = None;
    let mut totals: u64 = 0;
    let mut seen_header = false;
    let mut current_selected = false;
    let mut callee_selected = false;
    // After `calls=`, the next cost line is that call's inclusive cost.
    let mut pending_call: Option<u64> = None;
    for (lineno, line) in text.lines().enumerate() {
        let line = line.trim_end();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let first = line.as_bytes()[0];
        if first.is_ascii_digit() || first == b'+' || first == b'-' || first == b'*' {
            let col = column.ok_or_else(|| format!("line {}: a cost line before `events:`", lineno + 1))?;
            let fields: Vec<&str> = line.split_whitespace().collect();
            let cost = match fields.get(positions + col) {
                Some(v) => v.parse::<u64>().map_err(|e| format!("line {}: cost {v:?}: {e}", lineno + 1))?,
                None => 0,
            };
            match pending_call.take() {
                Some(count) => {
                    if current_selected && !callee_selected {
                        out.inclusive += cost;
                    }
                    if callee_selected && !current_selected {
                        out.calls += count;
                    }
                }
                None => {
                    if current_selected {
                        out.inclusive += cost;
                        out.own += cost;
                    }
                }
            }
            continue;
        }
        let (key, value) = match line.find(['=', ':']) {
            Some(i) => (&line[..i], line[i + 1..].trim()),
            None => continue,
        };
        match key {
            "fn" => {
                let current = name(value);
                current_selected = selected(&current);
                if current_selected && !out.functions.contains(&current) {
                    out.functions.push(current.clone());
                }
                pending_call = None;
            }
            "cfn" | "cfni" => {
                let callee = name(value);
                callee_selected = selected(&callee);
                if callee_selected && !out.functions.contains(&callee) {
                    out.functions.push(callee);
                }
            }
            "calls" => {
                let count = value.split_whitespace().next().and_then(|c| c.parse().ok()).unwrap_or(0);
                pending_call = Some(count);
            }
            "positions" => positions = value.split_whitespace().count().max(1),
            "events" => {
                seen_header = true;
                let events: Vec<&str> = value.split_whitespace().collect();
                let wanted = event.unwrap_or_else(|| events.first().copied().unwrap_or("Ir"));
                column = Some(
                    events
                        .iter()
                        .position(|e| *e == wanted)
                        .ok_or_else(|| format!("event {wanted} not in the profile's events ({value})"))?,
                );
                out.event = wanted.to_string();
            }
            "summary" | "totals" => {
                let fields: Vec<&str> = value.split_whitespace().collect();
                let v = column.and_then(|c| fields.get(c)).and_then(|v| v.parse::<u64>().ok()).unwrap_or(0);
                if key == "summary" {
                    summary = Some(summary.unwrap_or(0) + v);
                } else {
                    totals += v;
                }
            }
            _ => {}
        }
    }
    if !seen_header {
        return Err("not a callgrind profile (no `events:` line)".into());
    }
    if out.functions.is_empty() {
        return Err("no function of the profile is the one asked for".into());
    }
    out.total = summary.unwrap_or(totals);
    Ok(out)
}

/// One program run under callgrind.
#[derive(Clone, Debug)]
pub struct Run {
    pub profile: Inclusive,
    /// Wall seconds of the run under valgrind.
    pub seconds: f64,
    /// The program's output (stdout, then stderr less valgrind's own lines).
    pub log: String,
}

/// Run `program args` under `valgrind --tool=callgrind`, writing the profile
/// to `out`, and return the inclusive instruction count (Ir) of the
/// functions `selected` accepts.
pub fn run(
    valgrind: &Path,
    program: &Path,
    args: &[OsString],
    out: &Path,
    selected: &dyn Fn(&str) -> bool,
) -> Result<Run, String> {
    valgrind_version(valgrind)?;
    if let Some(d) = out.parent() {
        std::fs::create_dir_all(d).map_err(|e| format!("{}: {e}", d.display()))?;
    }
    let mut out_arg = OsString::from("--callgrind-out-file=");
    out_arg.push(out);
    let t = Instant::now();
    let o = Command::new(valgrind)
        .arg("--tool=callgrind")
        .arg(out_arg)
        .arg(program)
        .args(args)
        .output()
        .map_err(|e| format!("cannot run {}: {e}", valgrind.display()))?;
    let seconds = t.elapsed().as_secs_f64();
    let stderr = String::from_utf8_lossy(&o.stderr);
    let log = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        stderr.lines().filter(|l| !l.starts_with("==")).map(|l| format!("{l}\n")).collect::<String>()
    );
    if !o.status.success() {
        return Err(format!("{} under callgrind failed ({}):\n{log}{stderr}", program.display(), o.status));
    }
    let text = std::fs::read_to_string(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let profile = inclusive(&text, Some("Ir"), selected).map_err(|e| format!("{}: {e}", out.display()))?;
    Ok(Run { profile, seconds, log })
}
