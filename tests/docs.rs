//! The documentation a newcomer reads: the README stays a short page, every relative link in
//! the Markdown pages reaches a file (and a heading) of the repository, and no tracked file
//! cites a document the repository does not hold (the papers' facts are in
//! docs/references.md, under the section numbers the code cites).

use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Every tracked file (`git ls-files`), or `None` outside a git checkout.
fn tracked() -> Option<Vec<PathBuf>> {
    let o = Command::new("git")
        .args(["ls-files", "-z"])
        .current_dir(repo())
        .output()
        .ok()?;
    if !o.status.success() {
        return None;
    }
    Some(
        o.stdout
            .split(|b| *b == 0)
            .filter(|p| !p.is_empty())
            .map(|p| PathBuf::from(String::from_utf8_lossy(p).into_owned()))
            .collect(),
    )
}

#[test]
fn the_readme_is_a_short_page_with_the_two_set_up_commands() {
    let readme = std::fs::read_to_string(repo().join("README.md")).unwrap();
    let lines = readme.lines().count();
    assert!(lines <= 250, "README.md has {lines} lines (at most 250)");
    for command in [
        "cargo run --release -- run scenarios/paper_assisted.toml",
        "cargo test --release",
    ] {
        assert!(readme.contains(command), "README.md lacks `{command}`");
    }
    let ci = std::fs::read_to_string(repo().join(".ci/run")).unwrap();
    assert!(
        ci.lines().any(|l| l.trim() == "cargo test --release"),
        ".ci/run runs the README's test command"
    );
}

#[test]
fn no_tracked_file_cites_a_document_outside_the_repository() {
    let Some(files) = tracked() else {
        eprintln!("note: not a git checkout; the citation check needs `git ls-files`");
        return;
    };
    // The names of the documents that lived beside the repository (spelt in pieces so that this
    // file does not cite them itself).
    let outside = [
        format!("{}.md", "SPEC"),
        format!("{} §", "SPEC"),
        format!("{}_NOTES", "RAPIER"),
        format!("{}_NOTES", "SLURM"),
        format!("{}.md", "ARCHITECTURE"),
        format!("{}/{}", "shared", "SPEC"),
    ];
    let mut hits = Vec::new();
    for f in &files {
        let Ok(text) = std::fs::read_to_string(repo().join(f)) else {
            continue; // binary
        };
        for (n, line) in text.lines().enumerate() {
            for name in &outside {
                if line.contains(name.as_str()) {
                    hits.push(format!("{}:{}: {name}", f.display(), n + 1));
                }
            }
        }
    }
    assert!(
        hits.is_empty(),
        "citations of documents outside the repository:\n{}",
        hits.join("\n")
    );
}

/// GitHub's anchor of a Markdown heading: lower case, letters, digits, `-` and `_` kept, spaces
/// to `-`, everything else dropped.
fn anchor(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
            _ => None,
        })
        .collect()
}

/// The lines of `page` outside its fenced code blocks.
fn prose_lines(page: &str) -> Vec<&str> {
    let mut fenced = false;
    page.lines()
        .filter(|line| {
            let fence = line.trim_start().starts_with("```");
            fenced ^= fence;
            !fence && !fenced
        })
        .collect()
}

/// The anchors of `page`'s headings (outside code blocks).
fn anchors(page: &str) -> Vec<String> {
    prose_lines(page)
        .into_iter()
        .filter(|line| line.starts_with('#'))
        .map(|line| anchor(line.trim_start_matches('#')))
        .collect()
}

/// The targets of `[text](target)` links in `page`, outside code blocks and inline code.
fn links(page: &str) -> Vec<String> {
    let mut out = Vec::new();
    for line in prose_lines(page) {
        // Inline code spans hold no links.
        let prose: String = line.split('`').step_by(2).collect::<Vec<_>>().join(" ");
        let mut rest = prose.as_str();
        while let Some(i) = rest.find("](") {
            let after = &rest[i + 2..];
            let Some(j) = after.find(')') else { break };
            out.push(after[..j].to_string());
            rest = &after[j..];
        }
    }
    out
}

#[test]
fn every_relative_link_of_the_markdown_pages_resolves() {
    let mut pages: Vec<PathBuf> = vec![
        "README.md".into(),
        "BENCHMARKS.md".into(),
        "CHANGELOG.md".into(),
        "models/README.md".into(),
    ];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(repo().join("docs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "md"))
        .map(|p| p.strip_prefix(repo()).unwrap().to_path_buf())
        .collect();
    docs.sort();
    assert!(docs.len() >= 8, "the guides under docs/: {docs:?}");
    pages.extend(docs);
    let mut broken = Vec::new();
    let mut checked = 0;
    for page in &pages {
        let text = std::fs::read_to_string(repo().join(page)).unwrap();
        let dir = page.parent().unwrap_or(Path::new(""));
        for link in links(&text) {
            if link.contains("://") || link.starts_with("mailto:") {
                continue;
            }
            let (file, frag) = match link.split_once('#') {
                Some((f, a)) => (f, Some(a)),
                None => (link.as_str(), None),
            };
            let target = if file.is_empty() {
                page.clone()
            } else {
                dir.join(file)
            };
            checked += 1;
            let full = repo().join(&target);
            if !full.exists() {
                broken.push(format!(
                    "{}: {link} (no file {})",
                    page.display(),
                    target.display()
                ));
                continue;
            }
            if let (Some(a), true) = (frag, full.extension().is_some_and(|x| x == "md")) {
                let heads = anchors(&std::fs::read_to_string(&full).unwrap());
                if !heads.iter().any(|h| h == a) {
                    broken.push(format!("{}: {link} (no heading #{a})", page.display()));
                }
            }
        }
    }
    assert!(
        checked > 30,
        "only {checked} links found: the parser is broken"
    );
    assert!(broken.is_empty(), "broken links:\n{}", broken.join("\n"));
}
