//! The repository's citations of its own docs stay honest: every `docs/NAME.md §N` cited in a
//! source or doc names a heading of that file, every `docs/NAME.md "Title"` a heading with that
//! title, every relative link inside `docs/` reaches a file (and a heading, for `#anchor`s), and
//! no file cites the device or contract documents by bare name (they used to live outside the
//! repository; `scripts/doc-refs.py` rewrites bare citations into the `docs/` form).

use std::collections::BTreeSet;
use std::fs;
use std::path::{Path, PathBuf};

/// The documents that used to be cited by bare name (the `.md` is added where they are used, so
/// this file does not cite them itself).
const MOVED: [&str; 6] = [
    "scip",
    "gp9",
    "youbot",
    "interfaces",
    "thesis",
    "platform-notes",
];

/// Files whose text is checked.
const EXTENSIONS: [&str; 5] = ["rs", "md", "toml", "sh", "py"];

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ has a parent")
        .to_path_buf()
}

/// Every checked file under the repository root, as (path relative to the root, text), skipping
/// `target/` and hidden folders.
fn sources() -> Vec<(String, String)> {
    let root = root();
    let mut out = Vec::new();
    let mut stack = vec![root.clone()];
    while let Some(dir) = stack.pop() {
        let Ok(entries) = fs::read_dir(&dir) else {
            continue;
        };
        for e in entries.flatten() {
            let path = e.path();
            let name = e.file_name().to_string_lossy().into_owned();
            let Ok(kind) = e.file_type() else { continue };
            if kind.is_dir() {
                if name != "target" && !name.starts_with('.') {
                    stack.push(path);
                }
            } else if kind.is_file()
                && path
                    .extension()
                    .and_then(|x| x.to_str())
                    .is_some_and(|x| EXTENSIONS.contains(&x))
            {
                if let Ok(text) = fs::read_to_string(&path) {
                    let rel = path.strip_prefix(&root).unwrap().to_string_lossy();
                    out.push((rel.replace('\\', "/"), text));
                }
            }
        }
    }
    out.sort();
    out
}

/// The headings of a markdown text: (section number if the heading starts with one, such as
/// `1.2` from `### 1.2 Process data` or `2` from `## 2. Commands`; the title without the number
/// and without backticks; the GitHub anchor of the whole heading).
fn headings(text: &str) -> Vec<(Option<String>, String, String)> {
    let mut out = Vec::new();
    let mut fenced = false;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            continue;
        }
        if fenced || !line.starts_with('#') {
            continue;
        }
        let heading = line.trim_start_matches('#').trim();
        let body = heading.trim_start_matches('§');
        let number: String = body
            .chars()
            .take_while(|c| c.is_ascii_digit() || *c == '.')
            .collect();
        let rest = body[number.len()..].trim().replace('`', "");
        let number = number.trim_end_matches('.').to_string();
        let number = (!number.is_empty() && rest.len() < body.len()).then_some(number);
        out.push((number, rest, anchor(heading)));
    }
    out
}

/// GitHub's anchor for a heading: lower case, punctuation other than `-` and `_` dropped,
/// spaces to `-`.
fn anchor(heading: &str) -> String {
    heading
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            '-' | '_' => Some(c),
            c if c.is_alphanumeric() => Some(c),
            _ => None,
        })
        .flat_map(char::to_lowercase)
        .collect()
}

/// The section numbers cited right after `docs/NAME.md` in `after`: `§1`, `§1.2–§1.7`,
/// `§1, §6`, `§1.5, §1.6 and §2`, `§1.3 / §1.7` (a trailing full stop is punctuation).
fn cited_sections(after: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut s = after;
    loop {
        // Separators allowed before the next `§`: spaces, commas, dashes, slashes, "and".
        let trimmed = s.trim_start_matches([' ', ',', '–', '-', '/']);
        let trimmed = trimmed
            .strip_prefix("and ")
            .map_or(trimmed, |t| t.trim_start());
        let Some(rest) = trimmed.strip_prefix('§') else {
            break;
        };
        let number: String = rest
            .chars()
            .take_while(|c| c.is_ascii_digit() || *c == '.')
            .collect();
        let clean = number.trim_end_matches('.');
        if clean.is_empty() {
            break;
        }
        out.push(clean.to_string());
        s = &rest[number.len()..];
    }
    out
}

/// A quoted title right after `docs/NAME.md "`, if any.
fn cited_title(after: &str) -> Option<&str> {
    let rest = after.strip_prefix(" \"")?;
    rest.find('"').map(|end| &rest[..end])
}

/// Byte offsets of `needle` in `text`.
fn find_all<'a>(text: &'a str, needle: &'a str) -> impl Iterator<Item = usize> + 'a {
    text.match_indices(needle).map(|(i, _)| i)
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset].matches('\n').count() + 1
}

#[test]
fn every_cited_docs_section_is_a_heading() {
    let root = root();
    let mut problems = Vec::new();
    let mut citations = 0;
    for (path, text) in sources() {
        for at in find_all(&text, "docs/") {
            // The cited file's name: `docs/` then a name then `.md`, not part of a longer path.
            if at > 0 && text[..at].ends_with(|c: char| c.is_alphanumeric() || c == '_') {
                continue;
            }
            let rest = &text[at + "docs/".len()..];
            let name: String = rest
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '-' || *c == '_')
                .collect();
            let Some(after) = rest[name.len()..].strip_prefix(".md") else {
                continue;
            };
            let sections = cited_sections(after);
            let title = cited_title(after);
            // `docs/NAME.md` in upper case is a placeholder in prose about citations.
            let placeholder = name.chars().all(|c| !c.is_lowercase());
            if placeholder || (sections.is_empty() && title.is_none()) {
                continue;
            }
            let line = line_of(&text, at);
            let doc = root.join("docs").join(format!("{name}.md"));
            let Ok(doc_text) = fs::read_to_string(&doc) else {
                problems.push(format!("{path}:{line}: docs/{name}.md does not exist"));
                continue;
            };
            let heads = headings(&doc_text);
            for s in sections {
                citations += 1;
                if !heads
                    .iter()
                    .any(|(n, _, _)| n.as_deref() == Some(s.as_str()))
                {
                    problems.push(format!("{path}:{line}: docs/{name}.md has no section §{s}"));
                }
            }
            if let Some(t) = title {
                citations += 1;
                if !heads.iter().any(|(_, rest, _)| rest == t) {
                    problems.push(format!(
                        "{path}:{line}: docs/{name}.md has no heading \"{t}\""
                    ));
                }
            }
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
    // The repository cites its docs by section in well over a hundred places; finding almost
    // none would mean the scanner broke, not that the citations are fine.
    assert!(citations > 50, "only {citations} section citations found");
}

#[test]
fn no_bare_citation_of_a_moved_document() {
    let mut problems = Vec::new();
    for (path, text) in sources() {
        for name in MOVED {
            let needle = format!("{name}.md");
            for at in find_all(&text, &needle) {
                let before = &text[..at];
                // A path (docs/, ../shared/reference/, foo-) or a longer word: not bare.
                if before
                    .ends_with(|c: char| c.is_alphanumeric() || matches!(c, '_' | '/' | '.' | '-'))
                {
                    continue;
                }
                // A relative markdown link target (inside docs/ it is the sibling file).
                if before.ends_with("](") && path.starts_with("docs/") {
                    continue;
                }
                let line = line_of(&text, at);
                problems.push(format!(
                    "{path}:{line}: bare `{needle}`: cite docs/{needle} (scripts/doc-refs.py)"
                ));
            }
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
    // Once the lead has run the script on the listed paths this prints 0: then empty the list.
}

#[test]
fn links_inside_docs_reach_their_files_and_headings() {
    let root = root();
    let mut problems = Vec::new();
    for (path, text) in sources() {
        if !path.starts_with("docs/") || !path.ends_with(".md") {
            continue;
        }
        let dir = root.join(&path).parent().unwrap().to_path_buf();
        for at in find_all(&text, "](") {
            let rest = &text[at + 2..];
            let Some(end) = rest.find(')') else { continue };
            let target = &rest[..end];
            if target.contains("://") || target.starts_with("mailto:") || target.is_empty() {
                continue;
            }
            let (file, frag) = match target.split_once('#') {
                Some((f, a)) => (f, Some(a)),
                None => (target, None),
            };
            let line = line_of(&text, at);
            let file_path = if file.is_empty() {
                root.join(&path)
            } else {
                dir.join(file)
            };
            if !file_path.exists() {
                problems.push(format!("{path}:{line}: link to missing `{target}`"));
                continue;
            }
            if let (Some(frag), true) = (frag, file_path.extension().is_some_and(|e| e == "md")) {
                let anchors: BTreeSet<String> = headings(&fs::read_to_string(&file_path).unwrap())
                    .into_iter()
                    .map(|(_, _, a)| a)
                    .collect();
                if !anchors.contains(frag) {
                    problems.push(format!("{path}:{line}: no heading `#{frag}` in `{file}`"));
                }
            }
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn the_scanners_read_citations_as_written() {
    assert_eq!(cited_sections(" §1.2–§1.7)."), ["1.2", "1.7"]);
    assert_eq!(cited_sections(" §1, §6)"), ["1", "6"]);
    assert_eq!(cited_sections(" §1.5, §1.6 and §2;"), ["1.5", "1.6", "2"]);
    assert_eq!(cited_sections(" §1.3 / §1.7, re-declared."), ["1.3", "1.7"]);
    assert_eq!(cited_sections(" §1.8."), ["1.8"]);
    assert_eq!(cited_sections(" \"World files\""), Vec::<String>::new());
    assert_eq!(cited_title(" \"World files\"; more"), Some("World files"));
    let h = headings("# T\n## 1. Framing\n### 1.2 Process data\n```\n# not a heading\n```\n## `rota-sim run`\n## 2.3 Backtracking");
    assert_eq!(h[1].0.as_deref(), Some("1"));
    assert_eq!(h[2].0.as_deref(), Some("1.2"));
    assert_eq!(h[3], (None, "rota-sim run".into(), "rota-sim-run".into()));
    assert_eq!(h[4].0.as_deref(), Some("2.3"));
    assert_eq!(h.len(), 5);
    assert_eq!(
        anchor("3. URG-04LX-UG01 numbers and angles"),
        "3-urg-04lx-ug01-numbers-and-angles"
    );
}
