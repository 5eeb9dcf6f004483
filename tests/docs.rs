//! The documents as a newcomer meets them: every relative link of README.md, ARCHITECTURE.md
//! and docs/*.md leads somewhere (the file, and the heading when the link names one), and every
//! `apf-nav` command line they show is one the built binary accepts.

mod common;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The Markdown files of the front door and the guide.
fn documents() -> Vec<PathBuf> {
    let repo = common::repo();
    let mut docs = vec![repo.join("README.md"), repo.join("ARCHITECTURE.md")];
    let mut guide: Vec<PathBuf> = std::fs::read_dir(repo.join("docs"))
        .expect("docs/ is readable")
        .map(|e| e.expect("a docs/ entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    guide.sort();
    docs.extend(guide);
    docs
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The lines of a Markdown text outside fenced code blocks, with their numbers.
fn prose_lines(text: &str) -> Vec<(usize, &str)> {
    let mut fenced = false;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
        } else if !fenced {
            out.push((i + 1, line));
        }
    }
    out
}

/// A line without its inline code spans (a link inside backticks is not a link).
fn without_code_spans(line: &str) -> String {
    let mut out = String::new();
    let mut in_code = false;
    for c in line.chars() {
        if c == '`' {
            in_code = !in_code;
        } else if !in_code {
            out.push(c);
        }
    }
    out
}

/// The targets of the inline links and images of one line: `[text](target)`.
fn link_targets(line: &str) -> Vec<String> {
    let line = without_code_spans(line);
    let mut targets = Vec::new();
    let mut rest = line.as_str();
    while let Some(at) = rest.find("](") {
        let after = &rest[at + 2..];
        let Some(end) = after.find(')') else { break };
        let target = after[..end].split_whitespace().next().unwrap_or("");
        targets.push(target.to_string());
        rest = &after[end..];
    }
    targets
}

/// GitHub's anchor of a heading: lower case, punctuation dropped (but `-` and `_`), spaces
/// turned into `-`; a repeated anchor gets `-1`, `-2`, ...
fn anchors(text: &str) -> BTreeSet<String> {
    let mut seen = BTreeSet::new();
    for (_, line) in prose_lines(text) {
        let trimmed = line.trim_start();
        if !trimmed.starts_with('#') {
            continue;
        }
        let title = trimmed.trim_start_matches('#');
        if !title.starts_with(' ') {
            continue;
        }
        let base: String = title
            .trim()
            .to_lowercase()
            .chars()
            .filter(|c| c.is_alphanumeric() || *c == '-' || *c == '_' || *c == ' ')
            .map(|c| if c == ' ' { '-' } else { c })
            .collect();
        let mut anchor = base.clone();
        let mut n = 1;
        while seen.contains(&anchor) {
            anchor = format!("{base}-{n}");
            n += 1;
        }
        seen.insert(anchor);
    }
    seen
}

/// Why a link's target does not resolve, if it does not.
fn broken(doc: &Path, target: &str) -> Option<String> {
    if target.contains("://") || target.starts_with("mailto:") {
        return None;
    }
    let (file, anchor) = match target.split_once('#') {
        Some((f, a)) => (f, Some(a)),
        None => (target, None),
    };
    let dir = doc.parent().expect("a document's directory");
    let path = if file.is_empty() {
        doc.to_path_buf()
    } else {
        dir.join(file)
    };
    if !path.exists() {
        return Some(format!("{} does not exist", path.display()));
    }
    let anchor = anchor?;
    if path.extension().is_none_or(|e| e != "md") {
        return Some(format!(
            "#{anchor} on {}, which is not Markdown",
            path.display()
        ));
    }
    if anchors(&read(&path)).contains(anchor) {
        None
    } else {
        Some(format!("{} has no heading #{anchor}", path.display()))
    }
}

#[test]
fn every_relative_link_of_the_documents_resolves() {
    let mut problems = Vec::new();
    let mut checked = 0;
    for doc in documents() {
        let text = read(&doc);
        for (n, line) in prose_lines(&text) {
            for target in link_targets(line) {
                checked += 1;
                if let Some(why) = broken(&doc, &target) {
                    problems.push(format!("{}:{n}: ({target}): {why}", doc.display()));
                }
            }
        }
    }
    assert!(
        checked > 50,
        "only {checked} links found: is the parser broken?"
    );
    assert!(
        problems.is_empty(),
        "broken links:\n{}",
        problems.join("\n")
    );
}

/// The words of a shell command line: quotes and backslashes as `sh` reads them, a `#`
/// comment and a trailing `&` or redirection dropped.
fn shell_words(line: &str) -> Vec<String> {
    let mut words = Vec::new();
    let mut word = String::new();
    let mut has_word = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '\'' => {
                has_word = true;
                for q in chars.by_ref() {
                    if q == '\'' {
                        break;
                    }
                    word.push(q);
                }
            }
            '"' => {
                has_word = true;
                while let Some(q) = chars.next() {
                    match q {
                        '"' => break,
                        '\\' if matches!(chars.peek(), Some('"' | '\\' | '$' | '`')) => {
                            word.extend(chars.next());
                        }
                        _ => word.push(q),
                    }
                }
            }
            '\\' => {
                has_word = true;
                word.extend(chars.next());
            }
            '#' if !has_word => break,
            c if c.is_whitespace() => {
                if has_word {
                    words.push(std::mem::take(&mut word));
                    has_word = false;
                }
            }
            c => {
                has_word = true;
                word.push(c);
            }
        }
    }
    if has_word {
        words.push(word);
    }
    while words
        .last()
        .is_some_and(|w| w == "&" || w.starts_with('>') || w.starts_with("2>"))
    {
        words.pop();
    }
    if let Some(at) = words.iter().position(|w| w == ">" || w == "|" || w == "&&") {
        words.truncate(at);
    }
    words
}

/// `apf-nav`'s arguments in a command line, if it runs `apf-nav`: `apf-nav ARGS`,
/// `target/*/apf-nav ARGS`, or `cargo run [cargo options] [-- ARGS]` of the launcher.
fn apf_nav_args(words: &[String]) -> Option<Vec<String>> {
    let first = words.first()?;
    if first == "apf-nav" || first.ends_with("/apf-nav") {
        return Some(words[1..].to_vec());
    }
    if first != "cargo" || words.get(1).map(String::as_str) != Some("run") {
        return None;
    }
    let cargo_args = words.iter().take_while(|w| *w != "--");
    let other_package = cargo_args.clone().zip(words.iter().skip(1)).any(|(a, b)| {
        (a == "-p" || a == "--package" || a == "--bin") && b != "launcher" && b != "apf-nav"
    });
    if other_package {
        return None;
    }
    Some(
        words
            .iter()
            .skip_while(|w| *w != "--")
            .skip(1)
            .cloned()
            .collect(),
    )
}

/// Every command line a document shows: each line of a fenced block (with `\` continuations
/// joined), and each inline code span (which may run over a line break), that runs `apf-nav`.
fn command_lines(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let mut fenced = false;
    let mut pending: Option<(usize, String)> = None;
    // Prose between fences, as (line number, line), for the inline spans.
    let mut prose: Vec<(usize, &str)> = Vec::new();
    fn spans(prose: &mut Vec<(usize, &str)>, out: &mut Vec<(usize, String)>) {
        let mut in_code = false;
        let mut span = String::new();
        let mut start = 0;
        for (n, line) in prose.drain(..) {
            for (k, piece) in line.split('`').enumerate() {
                if k > 0 {
                    if in_code {
                        out.push((start, std::mem::take(&mut span)));
                    } else {
                        start = n;
                    }
                    in_code = !in_code;
                }
                if in_code {
                    span.push_str(piece);
                }
            }
            if in_code {
                span.push(' ');
            }
        }
    }
    for (i, line) in text.lines().enumerate() {
        if line.trim_start().starts_with("```") {
            if !fenced {
                spans(&mut prose, &mut out);
            }
            fenced = !fenced;
            continue;
        }
        if !fenced {
            prose.push((i + 1, line));
            continue;
        }
        let (n, mut joined) = pending.take().unwrap_or((i + 1, String::new()));
        let trimmed = line.trim();
        if let Some(head) = trimmed.strip_suffix('\\') {
            joined.push_str(head);
            joined.push(' ');
            pending = Some((n, joined));
        } else {
            joined.push_str(trimmed);
            out.push((n, joined));
        }
    }
    spans(&mut prose, &mut out);
    out.retain(|(_, l)| apf_nav_args(&shell_words(l)).is_some());
    out
}

/// A synopsis rather than a command: it has a placeholder (`NAME`, `[RUN_DIR]`, `FILE`, `...`).
fn is_synopsis(args: &[String]) -> bool {
    args.iter().any(|w| {
        let bare = w.trim_matches(|c| matches!(c, '[' | ']' | '<' | '>' | '.'));
        w.contains("...")
            || (!bare.is_empty()
                && bare.len() > 1
                && bare.chars().all(|c| c.is_ascii_uppercase() || c == '_'))
    })
}

/// The command lines a line with alternatives (`--aggregation clusters|sectors`) stands for:
/// one per alternative, the first word with a `|` taken apart.
fn alternatives(args: &[String]) -> Vec<Vec<String>> {
    match args.iter().position(|w| w.contains('|') && w != "|") {
        None => vec![args.to_vec()],
        Some(at) => args[at]
            .split('|')
            .flat_map(|choice| {
                let mut one = args.to_vec();
                one[at] = choice.to_string();
                alternatives(&one)
            })
            .collect(),
    }
}

#[test]
fn every_apf_nav_command_line_of_the_documents_parses() {
    let mut problems = Vec::new();
    let mut checked = 0;
    for doc in documents() {
        for (n, line) in command_lines(&read(&doc)) {
            let Some(args) = apf_nav_args(&shell_words(&line)) else {
                continue;
            };
            if is_synopsis(&args) {
                continue;
            }
            for args in alternatives(&args) {
                checked += 1;
                // `--help` after the arguments: the parser reads every one before it (an
                // unknown option or subcommand, a missing or bad value is an error), then
                // prints help and exits 0.
                let help = !args.iter().any(|a| a == "--help" || a == "-h");
                let out = Command::new(common::EXE)
                    .args(&args)
                    .args(help.then_some("--help"))
                    .current_dir(common::repo())
                    .output()
                    .expect("apf-nav runs");
                if out.status.code() != Some(0) {
                    problems.push(format!(
                        "{}:{n}: `{line}` -> exit {:?}: {}",
                        doc.display(),
                        out.status.code(),
                        String::from_utf8_lossy(&out.stderr).trim()
                    ));
                }
            }
        }
    }
    assert!(
        checked > 40,
        "only {checked} command lines found: is the parser broken?"
    );
    assert!(
        problems.is_empty(),
        "command lines apf-nav refuses:\n{}",
        problems.join("\n")
    );
}

#[test]
fn the_shell_words_are_read_as_sh_reads_them() {
    assert_eq!(
        shell_words(r#"cargo run --release -- --set planner.variant=\"escape\"   # a comment"#),
        [
            "cargo",
            "run",
            "--release",
            "--",
            "--set",
            "planner.variant=\"escape\""
        ]
    );
    assert_eq!(
        shell_words(r#"apf-nav --set 'foxglove.bind="127.0.0.1:0"' --quiet > /dev/null &"#),
        [
            "apf-nav",
            "--set",
            "foxglove.bind=\"127.0.0.1:0\"",
            "--quiet"
        ]
    );
    assert_eq!(
        apf_nav_args(&shell_words("cargo bench -p mission --bench steps")),
        None
    );
    assert_eq!(
        apf_nav_args(&shell_words("cargo run --release")),
        Some(Vec::new())
    );
}

#[test]
fn spans_over_a_line_break_synopses_and_alternatives_are_understood() {
    let text = "Run `apf-nav simulate\n--experiment 2` or `apf-nav repair RUN`.\n```sh\napf-nav validate \\\n  --set cycle=10ms\n```\n";
    let lines: Vec<String> = command_lines(text).into_iter().map(|(_, l)| l).collect();
    assert_eq!(
        lines,
        [
            "apf-nav simulate --experiment 2",
            "apf-nav repair RUN",
            "apf-nav validate  --set cycle=10ms"
        ]
    );
    let words = |l: &str| apf_nav_args(&shell_words(l)).unwrap();
    assert!(is_synopsis(&words("apf-nav repair RUN")));
    assert!(is_synopsis(&words("apf-nav status [RUN_DIR]")));
    assert!(!is_synopsis(&words("apf-nav export runs/X --out csv")));
    assert_eq!(
        alternatives(&words("apf-nav simulate --aggregation clusters|sectors")),
        [
            ["simulate", "--aggregation", "clusters"],
            ["simulate", "--aggregation", "sectors"]
        ]
    );
}

#[test]
fn anchors_are_made_as_github_makes_them() {
    let a = anchors("# Title\n## Against bare iceoryx2: `apf-nav profile`\n## Title\n```\n# not a heading\n```\n");
    assert!(a.contains("title") && a.contains("title-1"), "{a:?}");
    assert!(a.contains("against-bare-iceoryx2-apf-nav-profile"), "{a:?}");
    assert!(!a.contains("not-a-heading"), "{a:?}");
}

/// "issue 16" and the like, in any case: words a reader of the product has nothing to look up.
fn names_an_issue(text: &str) -> Option<String> {
    let lower = text.to_lowercase();
    lower.match_indices("issue ").find_map(|(at, _)| {
        let rest = &lower[at + "issue ".len()..];
        rest.starts_with(|c: char| c.is_ascii_digit())
            .then(|| lower[at..].chars().take(9).collect())
    })
}

#[test]
fn no_document_and_no_help_names_an_issue_number() {
    let mut problems = Vec::new();
    for doc in documents() {
        for (n, line) in read(&doc).lines().enumerate() {
            if let Some(hit) = names_an_issue(line) {
                problems.push(format!("{}:{}: {hit:?}", doc.display(), n + 1));
            }
        }
    }
    let subcommands = [
        "run", "validate", "plot", "profile", "repair", "clean", "export", "status", "simulate",
        "sweep",
    ];
    let processes = [
        "sim-robot",
        "serial-io",
        "virtual-mcu",
        "replay",
        "odometry",
        "planner",
        "range-sensor",
        "logger",
        "foxglove",
        "zenoh",
    ];
    let mut helps: Vec<Vec<&str>> = vec![vec!["--help"]];
    helps.extend(subcommands.iter().map(|s| vec![*s, "--help"]));
    helps.extend(processes.iter().map(|p| vec!["__process", *p, "--help"]));
    for args in helps {
        let out = Command::new(common::EXE)
            .args(&args)
            .output()
            .expect("apf-nav runs");
        let text = format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        if let Some(hit) = names_an_issue(&text) {
            problems.push(format!("apf-nav {}: {hit:?}", args.join(" ")));
        }
    }
    assert!(
        problems.is_empty(),
        "issue numbers:\n{}",
        problems.join("\n")
    );
}

#[test]
fn an_issue_number_is_recognised() {
    assert_eq!(
        names_an_issue("Worlds (Issue 15)").as_deref(),
        Some("issue 15)")
    );
    assert_eq!(names_an_issue("the issue tracker"), None);
}
