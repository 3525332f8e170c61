//! The repository stands alone: no file in it cites a document that is not in it.
//!
//! The walk covers every text file git knows of (tracked, plus untracked files that are not
//! ignored), or, without git, every file under the repository root; `target` folders and
//! binary files (a NUL byte, or not UTF-8) are skipped. On every line it looks for
//!
//! - (a) a path into the project's private folder of specifications, which a user does not
//!   have (the only exception: the line of `pearl-host/tests/cli.rs` that lists those names
//!   to check that the help texts never print them);
//! - (b) a citation of one of the project documents (the algorithm, domains, style,
//!   architecture, baselines and dependencies pages) that is not a path to an existing file,
//!   read from the repository root or from the citing file's folder: a bare name is not one;
//! - (c) a section cited for the algorithm or domains document under `docs/` that is not a
//!   heading of that file, or a section number written without `§` (or the word `section`);
//!   inside those two documents every `§N` refers to the document itself and is checked too;
//! - (d) a section of "the spec" (the word `spec` followed by `§`), a document that is not in
//!   the repository.
//!
//! Every offending line is printed as `file:line: reason`. `PEARL_CITATIONS_ROOT=DIR` checks
//! another copy of the tree instead of this one.
//!
//! The names the test looks for are assembled at run time, so that this file does not cite them.

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Component, Path, PathBuf};
use std::process::Command;

/// The file names of the project documents, without `.md`.
const DOC_STEMS: [&str; 6] = [
    "algorithm",
    "domains",
    "style",
    "architecture",
    "baselines",
    "dependencies",
];

/// The documents whose sections are cited, as repository paths (without `.md`).
const SECTIONED: [&str; 2] = ["docs/algorithm", "docs/domains"];

/// The one file allowed to name the private folder and the bare document names, and the start
/// of its one line that may (the list of names its help-text test looks for).
const EXEMPT_FILE: &str = "pearl-host/tests/cli.rs";
const EXEMPT_LINE_START: &str = "for missing in [";

/// The tree to check: `PEARL_CITATIONS_ROOT` if set (e.g. a scratch copy), else this repository.
fn root() -> PathBuf {
    let r = std::env::var_os("PEARL_CITATIONS_ROOT").map_or_else(
        || Path::new(env!("CARGO_MANIFEST_DIR")).join(".."),
        PathBuf::from,
    );
    r.canonicalize().unwrap_or(r)
}

/// Paths into the private specification folder, assembled so that this file holds none.
fn private_paths() -> Vec<String> {
    let shared = ["sha", "red"].concat();
    vec![
        format!("../{shared}"),
        format!("/work/{shared}"),
        format!("{shared}/spec/"),
        format!("{shared}/paper/"),
    ]
}

/// Repository-relative paths (with `/`) of the files to check.
fn files(root: &Path) -> Vec<String> {
    let out = Command::new("git")
        .arg("-C")
        .arg(root)
        .args([
            "ls-files",
            "-z",
            "--cached",
            "--others",
            "--exclude-standard",
        ])
        .output();
    let mut list: Vec<String> = match out {
        Ok(o) if o.status.success() => String::from_utf8_lossy(&o.stdout)
            .split('\0')
            .filter(|s| !s.is_empty())
            .map(str::to_string)
            .collect(),
        _ => {
            let mut v = Vec::new();
            walk(root, root, &mut v);
            v
        }
    };
    list.retain(|p| !p.split('/').any(|c| c == "target" || c == ".git") && root.join(p).is_file());
    list.sort();
    list.dedup();
    list
}

fn walk(root: &Path, dir: &Path, out: &mut Vec<String>) {
    let Ok(entries) = fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        let name = e.file_name();
        if name == "target" || name == ".git" {
            continue;
        }
        if p.is_dir() {
            walk(root, &p, out);
        } else if let Ok(rel) = p.strip_prefix(root) {
            let parts: Vec<String> = rel
                .components()
                .map(|c| c.as_os_str().to_string_lossy().into_owned())
                .collect();
            out.push(parts.join("/"));
        }
    }
}

/// The text of a file, or `None` for a binary one.
fn text(path: &Path) -> Option<String> {
    let bytes = fs::read(path).ok()?;
    if bytes.contains(&0) {
        return None;
    }
    String::from_utf8(bytes).ok()
}

/// `base/rel` with `.` and `..` resolved, relative to the root; `None` when it leaves the root.
fn normalise(base: &str, rel: &str) -> Option<String> {
    let mut parts: Vec<String> = base
        .split('/')
        .filter(|s| !s.is_empty())
        .map(str::to_string)
        .collect();
    for c in Path::new(rel).components() {
        match c {
            Component::Normal(s) => parts.push(s.to_string_lossy().into_owned()),
            Component::ParentDir => {
                parts.pop()?;
            }
            Component::CurDir => {}
            Component::RootDir | Component::Prefix(_) => return None,
        }
    }
    Some(parts.join("/"))
}

/// Section numbers of a Markdown file's headings: `## 3.4 Title`, `## §3.4 …`, `## 3. …`.
fn headings(body: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for line in body.lines() {
        let Some(rest) = line.strip_prefix('#') else {
            continue;
        };
        let rest = rest.trim_start_matches('#').trim_start();
        let rest = rest.strip_prefix('§').unwrap_or(rest);
        if let Some((num, after)) = number(rest)
            && (after.is_empty() || after.starts_with(['.', ' ']))
        {
            out.insert(num);
        }
    }
    out
}

/// A section number `D(.D)*` at the start of `s`, and what follows it.
fn number(s: &str) -> Option<(String, &str)> {
    let digits = |t: &str| t.bytes().take_while(u8::is_ascii_digit).count();
    let mut end = digits(s);
    if end == 0 {
        return None;
    }
    loop {
        let rest = &s[end..];
        if rest.starts_with('.') && digits(&rest[1..]) > 0 {
            end += 1 + digits(&rest[1..]);
        } else {
            break;
        }
    }
    Some((s[..end].to_string(), &s[end..]))
}

/// The sections cited at the start of `s` (after a document name): `§2`, `§3.1–3.2`,
/// `§4, §7, §8`, `§2 and §4`, `section 5`. `Err(())` when a bare number follows (no `§`).
fn cited_sections(s: &str) -> Result<Vec<String>, ()> {
    let mut out = Vec::new();
    let mut rest = s.trim_start();
    let marker = |t: &str| -> Option<usize> {
        if t.starts_with('§') {
            Some('§'.len_utf8())
        } else {
            ["sections ", "section ", "Sections ", "Section "]
                .iter()
                .find(|m| t.starts_with(*m))
                .map(|m| m.len())
        }
    };
    match marker(rest) {
        Some(n) => rest = rest[n..].trim_start(),
        None => {
            return if number(rest).is_some() {
                Err(())
            } else {
                Ok(out)
            };
        }
    }
    let Some((num, after)) = number(rest) else {
        return Ok(out);
    };
    out.push(num);
    rest = after;
    loop {
        let t = rest.trim_start();
        // A range: the end may omit the marker.
        if let Some(r) = t.strip_prefix('–').or_else(|| t.strip_prefix('-')) {
            let r = r.trim_start();
            let r = marker(r).map_or(r, |n| r[n..].trim_start());
            if let Some((num, after)) = number(r) {
                out.push(num);
                rest = after;
                continue;
            }
            break;
        }
        // A list: each item carries its marker.
        let item = t
            .strip_prefix(',')
            .or_else(|| t.strip_prefix("and "))
            .map(str::trim_start)
            .map(|r| r.strip_prefix("and ").map_or(r, str::trim_start));
        if let Some(r) = item
            && let Some(n) = marker(r)
            && let Some((num, after)) = number(r[n..].trim_start())
        {
            out.push(num);
            rest = after;
            continue;
        }
        break;
    }
    Ok(out)
}

/// The checker: the repository root and the headings of the sectioned documents.
struct Checker {
    root: PathBuf,
    private: Vec<String>,
    names: Vec<String>,
    sections: BTreeMap<String, BTreeSet<String>>,
}

impl Checker {
    fn new(root: PathBuf) -> Self {
        let mut sections = BTreeMap::new();
        for stem in SECTIONED {
            let path = format!("{stem}.md");
            if let Some(body) = text(&root.join(&path)) {
                sections.insert(path, headings(&body));
            }
        }
        Checker {
            root,
            private: private_paths(),
            names: DOC_STEMS.iter().map(|s| format!("{s}.md")).collect(),
            sections,
        }
    }

    /// The repository path a citation `token` in `file` names, if it is an existing file.
    fn resolve(&self, file: &str, token: &str) -> Option<String> {
        let dir = file.rsplit_once('/').map_or("", |(d, _)| d);
        ["", dir]
            .iter()
            .filter_map(|base| normalise(base, token))
            .find(|p| self.root.join(p).is_file())
    }

    /// Every problem of one line of `file`.
    fn line(&self, file: &str, line: &str) -> Vec<String> {
        let mut why = Vec::new();
        if file == EXEMPT_FILE && line.trim_start().starts_with(EXEMPT_LINE_START) {
            return why;
        }
        // (a)
        for p in &self.private {
            if line.contains(p.as_str()) {
                why.push(format!("names `{p}`, a folder outside the repository"));
                break;
            }
        }
        // (b), (c)
        for name in &self.names {
            let mut from = 0;
            while let Some(i) = line[from..].find(name.as_str()) {
                let start = from + i;
                let end = start + name.len();
                from = end;
                let before = line[..start].chars().next_back();
                let after = line[end..].chars().next();
                if before.is_some_and(|c| c.is_alphanumeric() || c == '_')
                    || after.is_some_and(|c| c.is_alphanumeric() || c == '_')
                {
                    continue;
                }
                let tok_start = line[..start]
                    .char_indices()
                    .rev()
                    .take_while(|(_, c)| c.is_ascii_alphanumeric() || "_./-".contains(*c))
                    .last()
                    .map_or(start, |(j, _)| j);
                let token = &line[tok_start..end];
                let Some(path) = (!token.starts_with('/'))
                    .then(|| self.resolve(file, token))
                    .flatten()
                else {
                    why.push(format!(
                        "cites `{token}`, which is not a file of the repository \
                         (write a repository path, e.g. docs/{name})"
                    ));
                    continue;
                };
                if let Some(heads) = self.sections.get(&path) {
                    match cited_sections(&line[end..]) {
                        Err(()) => why.push(format!("cites a section of `{token}` without `§`")),
                        Ok(secs) => {
                            for s in secs {
                                if !heads.contains(&s) {
                                    why.push(format!(
                                        "cites §{s} of {path}, which has no such heading"
                                    ));
                                }
                            }
                        }
                    }
                }
            }
        }
        // (c) inside the sectioned documents: every § is the document's own.
        if let Some(heads) = self.sections.get(file) {
            let mut from = 0;
            while let Some(i) = line[from..].find('§') {
                let start = from + i;
                from = start + '§'.len_utf8();
                if let Ok(secs) = cited_sections(&line[start..]) {
                    for s in secs {
                        if !heads.contains(&s) {
                            why.push(format!("cites its own §{s}, which is not a heading"));
                        }
                    }
                }
            }
        }
        // (d)
        let lower = line.to_lowercase();
        let mut from = 0;
        while let Some(i) = lower[from..].find("spec") {
            let start = from + i;
            from = start + 4;
            let before = lower[..start].chars().next_back();
            if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
                continue;
            }
            if lower[from..].trim_start().starts_with('§') {
                why.push("cites a section of \"the spec\", which is not in the repository".into());
            }
        }
        why.dedup();
        why
    }

    /// Every problem of every file, as `file:line: reason`.
    fn all(&self) -> Vec<String> {
        let mut out = Vec::new();
        for file in files(&self.root) {
            let Some(body) = text(&self.root.join(&file)) else {
                continue;
            };
            for (i, line) in body.lines().enumerate() {
                for why in self.line(&file, line) {
                    out.push(format!("{file}:{}: {why}", i + 1));
                }
            }
        }
        out
    }
}

#[test]
fn no_file_cites_a_document_outside_the_repository() {
    let checker = Checker::new(root());
    assert_eq!(
        checker.sections.len(),
        SECTIONED.len(),
        "the algorithm and domains documents must exist under docs/"
    );
    let bad = checker.all();
    let lines: BTreeSet<String> = bad
        .iter()
        .map(|b| b.splitn(3, ':').take(2).collect::<Vec<_>>().join(":"))
        .collect();
    assert!(
        bad.is_empty(),
        "{} problems on {} lines cite what is not in the repository:\n{}",
        bad.len(),
        lines.len(),
        bad.join("\n")
    );
}

#[test]
fn the_documents_have_the_numbered_sections_the_code_cites() {
    let checker = Checker::new(root());
    let alg = &checker.sections[&format!("{}.md", SECTIONED[0])];
    for s in [
        "1", "2", "3", "3.1", "3.2", "3.3", "3.4", "3.5", "3.6", "3.7", "3.8", "4", "5", "6", "7",
    ] {
        assert!(
            alg.contains(s),
            "the algorithm document has no §{s}: {alg:?}"
        );
    }
    let dom = &checker.sections[&format!("{}.md", SECTIONED[1])];
    for s in ["0", "1", "2", "3", "4", "5", "6", "7", "8"] {
        assert!(dom.contains(s), "the domains document has no §{s}: {dom:?}");
    }
}

#[test]
fn the_scanner_flags_bare_names_missing_sections_and_private_paths() {
    let checker = Checker::new(root());
    let alg = format!("{}.md", DOC_STEMS[0]);
    let dom = format!("{}.md", DOC_STEMS[1]);
    let style = format!("{}.md", DOC_STEMS[2]);
    let sec = '§';
    let src = "pearl-core/src/agent.rs";
    let ok = |line: String| {
        let why = checker.line(src, &line);
        assert!(why.is_empty(), "{line:?} was flagged: {why:?}");
    };
    let bad = |file: &str, line: String, what: &str| {
        let why = checker.line(file, &line);
        assert!(
            why.iter().any(|w| w.contains(what)),
            "{line:?} in {file} was not flagged with {what:?}: {why:?}"
        );
    };
    ok(format!("/// The β schedule (docs/{alg} {sec}3.7)."));
    ok(format!("//! loop (paper Alg. 1; docs/{alg} {sec}2–4): act"));
    ok(format!(
        "/// ranks (docs/{alg} {sec}3.1–3.2), see docs/{dom} {sec}4, {sec}7, {sec}8."
    ));
    ok(format!("# (docs/{alg} section 6)."));
    ok(format!("// (docs/{dom} {sec}1, {sec}6–{sec}8)."));
    let rel = checker.line(
        "pearl-core/README.md",
        &format!("see ../docs/{alg} {sec}2 and {sec}4"),
    );
    assert!(rel.is_empty(), "{rel:?}");
    bad(src, format!("see ../docs/{alg} {sec}2"), "not a file");
    ok("no citation here, spectral §1 of something".to_string());
    bad(src, format!("/// (algorithm {alg} {sec}2)"), "not a file");
    bad(src, format!("/// ({alg} {sec}2)"), "not a file");
    bad(src, format!("/// (docs/docs/{alg} {sec}2)"), "not a file");
    bad(src, format!("/// ({style}, \"Capacity\")"), "not a file");
    bad(src, format!("/// (/abs/docs/{alg})"), "not a file");
    bad(src, format!("/// (docs/{alg} {sec}9)"), "no such heading");
    bad(src, format!("/// (docs/{alg} {sec}3.1–3.9)"), "§3.9");
    bad(
        src,
        format!("/// (docs/{dom} {sec}4, {sec}7, {sec}12)"),
        "§12",
    );
    bad(
        src,
        format!("# the run of docs/{dom} 7, slip off"),
        "without `§`",
    );
    bad(src, format!("/// (spec {sec}3.4)"), "the spec");
    for p in private_paths() {
        bad(
            src,
            format!("// rows printed in {p}x"),
            "outside the repository",
        );
    }
    let missing = format!("for missing in [\"{alg}\", \"{}\"] {{", private_paths()[0]);
    assert!(checker.line(EXEMPT_FILE, &missing).is_empty());
    bad(
        "pearl-host/tests/other.rs",
        missing,
        "outside the repository",
    );
    bad(
        EXEMPT_FILE,
        format!("let x = \"{}\";", private_paths()[0]),
        "outside",
    );
    let alg_doc = format!("{}.md", SECTIONED[0]);
    bad(&alg_doc, format!("as {sec}3.9 says"), "own §3.9");
    let own = checker.line(&alg_doc, &format!("as {sec}3.4 says"));
    assert!(own.is_empty(), "{own:?}");
}
