//! The book's internal links (`docs/src/`): every chapter in `SUMMARY.md` exists, every
//! link between pages names a page of the book and, with `#…`, a heading of that page (as
//! mdBook makes heading ids), and no page links to a repository file, which would be
//! broken in the copy of the book that the playground's dist serves at `/docs/` (files
//! under `docs/src/`, such as its images, are the book's own and fine). The README's
//! relative links must name files of the repository.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The Markdown text outside fenced code blocks and inline code spans, line by line.
fn prose(text: &str) -> Vec<(usize, String)> {
    let mut in_fence = false;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim_start().starts_with("```") {
            in_fence = !in_fence;
            continue;
        }
        if in_fence {
            continue;
        }
        let mut kept = String::new();
        let mut in_code = false;
        for ch in line.chars() {
            if ch == '`' {
                in_code = !in_code;
            } else if !in_code {
                kept.push(ch);
            }
        }
        out.push((i + 1, kept));
    }
    out
}

/// The targets of the inline links `[text](target)` in `line`.
fn link_targets(line: &str) -> Vec<String> {
    let mut targets = Vec::new();
    let mut rest = line;
    while let Some(at) = rest.find("](") {
        let after = &rest[at + 2..];
        match after.find(')') {
            Some(end) => {
                targets.push(after[..end].trim().to_string());
                rest = &after[end..];
            }
            None => break,
        }
    }
    targets
}

/// mdBook's id of a heading: lower case, whitespace to `-`, and only alphanumerics, `-`
/// and `_` kept (its `normalize_id`); a repeated id gets `-1`, `-2`, ….
fn heading_ids(text: &str) -> BTreeSet<String> {
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    let mut ids = BTreeSet::new();
    let mut in_fence = false;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            in_fence = !in_fence;
        }
        if in_fence || !line.starts_with('#') {
            continue;
        }
        let title = line.trim_start_matches('#').trim();
        let id: String = title
            .chars()
            .filter_map(|c| {
                if c.is_alphanumeric() || c == '_' || c == '-' {
                    Some(c.to_lowercase().next().unwrap_or(c))
                } else if c.is_whitespace() {
                    Some('-')
                } else {
                    None
                }
            })
            .collect();
        let n = seen.entry(id.clone()).or_insert(0);
        ids.insert(if *n == 0 {
            id.clone()
        } else {
            format!("{id}-{n}")
        });
        *n += 1;
    }
    ids
}

fn is_external(target: &str) -> bool {
    target.starts_with("https://") || target.starts_with("http://") || target.starts_with("mailto:")
}

/// Every broken link of the book's page `page` (a path relative to `src`).
fn broken_links(src: &Path, page: &Path, pages: &BTreeMap<PathBuf, String>) -> Vec<String> {
    let text = &pages[page];
    let mut broken = Vec::new();
    for (line, kept) in prose(text) {
        for target in link_targets(&kept) {
            if is_external(&target) {
                continue;
            }
            let (path, anchor) = match target.split_once('#') {
                Some((p, a)) => (p, Some(a)),
                None => (target.as_str(), None),
            };
            let linked = if path.is_empty() {
                page.to_path_buf()
            } else {
                let joined = page.parent().unwrap_or(Path::new("")).join(path);
                PathBuf::from(joined.to_string_lossy().replace("./", ""))
            };
            let at = format!("{}:{line}: ({target})", page.display());
            let Some(linked_text) = pages.get(&linked) else {
                // A file of the book's own (an image under docs/src): mdBook copies it.
                if !path.ends_with(".md") && src.join(&linked).is_file() {
                    continue;
                }
                let why = if src.join(&linked).exists() || !path.ends_with(".md") {
                    "not a page of the book (write a repository path as `code`: the book is \
                     also served from the playground's dist, without the repository)"
                } else {
                    "no such page"
                };
                broken.push(format!("{at} {why}"));
                continue;
            };
            if let Some(anchor) = anchor
                && !heading_ids(linked_text).contains(anchor)
            {
                broken.push(format!("{at} no heading with id `{anchor}` there"));
            }
        }
    }
    broken
}

fn book_pages(src: &Path) -> BTreeMap<PathBuf, String> {
    let mut pages = BTreeMap::new();
    for entry in std::fs::read_dir(src).expect("docs/src") {
        let path = entry.expect("entry").path();
        if path.extension().is_some_and(|e| e == "md") {
            let name = path.strip_prefix(src).expect("under src").to_path_buf();
            pages.insert(name, std::fs::read_to_string(&path).expect("page"));
        }
    }
    pages
}

#[test]
fn every_link_between_the_books_pages_resolves() {
    let src = root().join("docs/src");
    let pages = book_pages(&src);
    assert!(
        pages.contains_key(Path::new("SUMMARY.md")),
        "docs/src/SUMMARY.md"
    );
    let broken: Vec<String> = pages
        .keys()
        .flat_map(|p| broken_links(&src, p, &pages))
        .collect();
    assert!(
        broken.is_empty(),
        "broken links in the book:\n{}",
        broken.join("\n")
    );
}

#[test]
fn every_page_is_in_the_summary_and_every_summary_entry_exists() {
    let src = root().join("docs/src");
    let pages = book_pages(&src);
    let summary: BTreeSet<PathBuf> = prose(&pages[Path::new("SUMMARY.md")])
        .iter()
        .flat_map(|(_, l)| link_targets(l))
        .map(PathBuf::from)
        .collect();
    for entry in &summary {
        assert!(
            pages.contains_key(entry),
            "SUMMARY.md lists {} but there is no such page",
            entry.display()
        );
    }
    for page in pages.keys().filter(|p| *p != Path::new("SUMMARY.md")) {
        assert!(
            summary.contains(page),
            "{} is not in SUMMARY.md, so the book does not show it",
            page.display()
        );
    }
}

#[test]
fn the_readmes_relative_links_name_files_of_the_repository() {
    let readme = std::fs::read_to_string(root().join("README.md")).expect("README.md");
    for (line, kept) in prose(&readme) {
        for target in link_targets(&kept).into_iter().filter(|t| !is_external(t)) {
            let path = target.split('#').next().unwrap_or_default();
            assert!(
                path.is_empty() || root().join(path).exists(),
                "README.md:{line}: ({target}) names no file of the repository"
            );
        }
    }
}

#[test]
fn the_checker_catches_what_it_is_for() {
    let mut pages = BTreeMap::new();
    pages.insert(
        PathBuf::from("a.md"),
        "# A page\n\n## Its part\n\n[ok](b.md#a-heading) [ok](#its-part) `[code](nope.md)`\n\
         [gone](c.md) [no anchor](b.md#other) [file](../src/lib.rs) [web](https://x.org)\n"
            .to_string(),
    );
    pages.insert(PathBuf::from("b.md"), "# A heading\n".to_string());
    let broken = broken_links(Path::new("/nonexistent"), Path::new("a.md"), &pages);
    assert_eq!(broken.len(), 3, "{broken:#?}");
    assert!(broken[0].contains("(c.md) no such page"), "{}", broken[0]);
    assert!(
        broken[1].contains("no heading with id `other`"),
        "{}",
        broken[1]
    );
    assert!(
        broken[2].contains("not a page of the book"),
        "{}",
        broken[2]
    );
    assert_eq!(
        heading_ids("# The original's YAML `configs`\n# Same\n# Same\n"),
        ["same", "same-1", "the-originals-yaml-configs"]
            .map(String::from)
            .into()
    );
}
