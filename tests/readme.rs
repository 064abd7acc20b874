//! The README and the guide (docs/) stay true: the guide's config and custom map parse and
//! validate, every relative link and image points at a file (and a heading) that exists, no
//! code block is left without a language (rustdoc would compile it as Rust), and the README
//! stays short.

use std::collections::HashSet;
use std::path::{Component, Path, PathBuf};

use pulldown_cmark::{CodeBlockKind, Event, Options, Parser, Tag, TagEnd};

/// The repository's root.
fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// GitHub's Markdown, as far as the parse of links and code blocks goes.
fn options() -> Options {
    Options::ENABLE_TABLES
        | Options::ENABLE_FOOTNOTES
        | Options::ENABLE_STRIKETHROUGH
        | Options::ENABLE_TASKLISTS
}

/// README.md and every Markdown file under docs/, relative to the root, sorted.
fn markdown_files() -> Vec<PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        let entries = std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
        for entry in entries {
            let path = entry.expect("a directory entry").path();
            if path.is_dir() {
                walk(&path, out);
            } else if path.extension().is_some_and(|e| e == "md") {
                out.push(path);
            }
        }
    }
    let mut files = vec![root().join("README.md")];
    walk(&root().join("docs"), &mut files);
    let mut files: Vec<PathBuf> = files
        .into_iter()
        .map(|p| {
            p.strip_prefix(root())
                .expect("under the root")
                .to_path_buf()
        })
        .collect();
    files.sort();
    files
}

fn read(relative: &Path) -> String {
    std::fs::read_to_string(root().join(relative))
        .unwrap_or_else(|e| panic!("{}: {e}", relative.display()))
}

/// The 1-based line of byte `offset` in `text`.
fn line_of(text: &str, offset: usize) -> usize {
    text[..offset].matches('\n').count() + 1
}

/// The contents of the fenced code blocks of `text` whose language is `lang`.
fn code_blocks(text: &str, lang: &str) -> Vec<String> {
    let mut blocks = Vec::new();
    let mut current: Option<String> = None;
    for event in Parser::new_ext(text, options()) {
        match event {
            Event::Start(Tag::CodeBlock(CodeBlockKind::Fenced(info)))
                if info.split([',', ' ']).next() == Some(lang) =>
            {
                current = Some(String::new());
            }
            Event::Text(t) => {
                if let Some(block) = current.as_mut() {
                    block.push_str(&t);
                }
            }
            Event::End(TagEnd::CodeBlock) => blocks.extend(current.take()),
            _ => {}
        }
    }
    blocks
}

/// GitHub's anchor of a heading's text: lower case, spaces to hyphens, and every character
/// but letters, digits, `-` and `_` dropped.
fn slug(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            '-' | '_' => Some(c),
            c if c.is_alphanumeric() => Some(c),
            _ => None,
        })
        .collect()
}

/// The anchors of `text`'s headings, as GitHub makes them: a repeated one gets `-1`, `-2`, ...
fn anchors(text: &str) -> HashSet<String> {
    let mut anchors = HashSet::new();
    let mut heading: Option<String> = None;
    for event in Parser::new_ext(text, options()) {
        match event {
            Event::Start(Tag::Heading { .. }) => heading = Some(String::new()),
            Event::Text(t) | Event::Code(t) => {
                if let Some(h) = heading.as_mut() {
                    h.push_str(&t);
                }
            }
            Event::End(TagEnd::Heading(_)) => {
                let base = slug(&heading.take().unwrap_or_default());
                let mut anchor = base.clone();
                let mut n = 0;
                while !anchors.insert(anchor.clone()) {
                    n += 1;
                    anchor = format!("{base}-{n}");
                }
            }
            _ => {}
        }
    }
    anchors
}

/// `%XX` escapes decoded (a link to `a%20b.md` names `a b.md`).
fn percent_decode(s: &str) -> String {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        let hex = bytes
            .get(i + 1..i + 3)
            .and_then(|h| std::str::from_utf8(h).ok())
            .and_then(|h| u8::from_str_radix(h, 16).ok());
        match (bytes[i], hex) {
            (b'%', Some(b)) => {
                out.push(b);
                i += 3;
            }
            (b, _) => {
                out.push(b);
                i += 1;
            }
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// `path` with its `.` and `..` resolved, without touching the file system; `None` when it
/// climbs above its start.
fn normalise(path: &Path) -> Option<PathBuf> {
    let mut out = PathBuf::new();
    for part in path.components() {
        match part {
            Component::CurDir => {}
            Component::ParentDir => {
                if !out.pop() {
                    return None;
                }
            }
            Component::Normal(p) => out.push(p),
            Component::RootDir | Component::Prefix(_) => {}
        }
    }
    Some(out)
}

/// What is wrong with the relative links and images of `text` (the file `file`, relative to
/// the root), one line each, naming the file, its line and the link. `exists` and
/// `anchors_of` see the repository (relative paths from its root), so a test can fake them.
fn broken_links(
    file: &Path,
    text: &str,
    exists: &dyn Fn(&Path) -> bool,
    anchors_of: &dyn Fn(&Path) -> Option<HashSet<String>>,
) -> Vec<String> {
    let dir = file.parent().unwrap_or(Path::new(""));
    let mut broken = Vec::new();
    for (event, range) in Parser::new_ext(text, options()).into_offset_iter() {
        let (kind, dest) = match event {
            Event::Start(Tag::Link { dest_url, .. }) => ("link", dest_url),
            Event::Start(Tag::Image { dest_url, .. }) => ("image", dest_url),
            _ => continue,
        };
        let dest = dest.to_string();
        let external = ["http://", "https://", "mailto:"]
            .iter()
            .any(|scheme| dest.starts_with(scheme));
        if external {
            continue;
        }
        let at = format!(
            "{}:{}: {kind} `{dest}`",
            file.display(),
            line_of(text, range.start)
        );
        let (path, anchor) = match dest.split_once('#') {
            Some((path, anchor)) => (path, Some(anchor)),
            None => (dest.as_str(), None),
        };
        let path = percent_decode(path);
        if path.is_empty() {
            let anchor = anchor.map(percent_decode).unwrap_or_default();
            if !anchor.is_empty() && !anchors(text).contains(&anchor) {
                broken.push(format!("{at}: no heading #{anchor} in {}", file.display()));
            }
            continue;
        }
        let target = if let Some(from_root) = path.strip_prefix('/') {
            normalise(Path::new(from_root))
        } else {
            normalise(&dir.join(&path))
        };
        let Some(target) = target else {
            broken.push(format!("{at}: points outside the repository"));
            continue;
        };
        if !exists(&target) {
            broken.push(format!("{at}: no file {}", target.display()));
            continue;
        }
        let Some(anchor) = anchor.filter(|a| !a.is_empty()) else {
            continue;
        };
        if target.extension().is_some_and(|e| e == "md") {
            let known = anchors_of(&target).unwrap_or_default();
            if !known.contains(&percent_decode(anchor)) {
                broken.push(format!(
                    "{at}: no heading #{anchor} in {}",
                    target.display()
                ));
            }
        }
    }
    broken
}

/// The code blocks of `text` that name no language, with their lines: an indented block or
/// a bare fence, which rustdoc compiles as Rust in a file included for doctests.
fn unlabelled_code_blocks(file: &Path, text: &str) -> Vec<String> {
    let mut found = Vec::new();
    for (event, range) in Parser::new_ext(text, options()).into_offset_iter() {
        let what = match event {
            Event::Start(Tag::CodeBlock(CodeBlockKind::Indented)) => "an indented block",
            Event::Start(Tag::CodeBlock(CodeBlockKind::Fenced(info))) if info.trim().is_empty() => {
                "a fence without a language"
            }
            _ => continue,
        };
        let line = line_of(text, range.start);
        found.push(format!("{}:{line}: {what}", file.display()));
    }
    found
}

#[test]
fn guide_config_and_map_are_valid() {
    let page = read(Path::new("docs/guide/configuration.md"));
    let blocks = code_blocks(&page, "toml");
    assert_eq!(
        blocks.len(),
        2,
        "the configuration page has a config and a map example"
    );
    let config = hgb::run::config::RunConfig::from_toml(&blocks[0], &[]).unwrap();
    config.validate().unwrap();
    assert_eq!(config.run.env, "hooks-far");
    let map = hgb_envs::PointEnvConfig::from_toml_str(&blocks[1]).unwrap();
    assert_eq!(map.name, "box");
    assert_eq!(map.walls.len(), 2);
}

#[test]
fn readme_is_at_most_250_lines() {
    let lines = read(Path::new("README.md")).lines().count();
    assert!(
        lines <= 250,
        "README.md has {lines} lines: move the rest into a page of docs/guide/"
    );
}

#[test]
fn every_relative_link_and_image_of_the_readme_and_the_guide_exists() {
    let exists = |p: &Path| root().join(p).exists();
    let anchors_of = |p: &Path| {
        std::fs::read_to_string(root().join(p))
            .ok()
            .map(|t| anchors(&t))
    };
    let files = markdown_files();
    assert!(
        files.iter().any(|f| f.starts_with("docs/guide")),
        "the guide's pages are found: {files:?}"
    );
    let broken: Vec<String> = files
        .iter()
        .flat_map(|f| broken_links(f, &read(f), &exists, &anchors_of))
        .collect();
    assert!(broken.is_empty(), "broken links:\n{}", broken.join("\n"));
}

#[test]
fn every_code_block_of_the_readme_and_the_guide_names_its_language() {
    let unlabelled: Vec<String> = markdown_files()
        .iter()
        .flat_map(|f| unlabelled_code_blocks(f, &read(f)))
        .collect();
    assert!(
        unlabelled.is_empty(),
        "code blocks without a language (```text, ```sh, ...):\n{}",
        unlabelled.join("\n")
    );
}

#[test]
fn the_readme_and_the_guide_link_to_every_guide_page() {
    let index = read(Path::new("docs/guide/README.md"));
    let readme = read(Path::new("README.md"));
    for page in markdown_files() {
        let Ok(name) = page.strip_prefix("docs/guide") else {
            continue;
        };
        if name == Path::new("README.md") {
            assert!(
                readme.contains("(docs/guide/README.md)"),
                "README.md links the index"
            );
            continue;
        }
        let name = name.display().to_string();
        assert!(
            index.contains(&format!("]({name})")),
            "docs/guide/README.md links {name}"
        );
        assert!(
            readme.contains(&format!("](docs/guide/{name})")),
            "README.md links docs/guide/{name}"
        );
    }
}

#[test]
fn the_link_check_finds_what_is_broken() {
    let files: HashSet<&Path> = [
        "README.md",
        "docs/guide/a.md",
        "docs/guide/b c.md",
        "docs/pic.png",
        "src",
    ]
    .into_iter()
    .map(Path::new)
    .collect();
    let exists = |p: &Path| files.contains(p);
    let anchors_of = |p: &Path| match p.to_str() {
        Some("docs/guide/a.md") => Some(anchors("# A page\n## Two: `--x`, y\n## Two: `--x`, y\n")),
        Some("README.md") => Some(anchors("# hgb\n")),
        _ => Some(HashSet::new()),
    };
    let page = "\
# Here
[fine](a.md) [fine](a.md#two---x-y) [fine](a.md#two---x-y-1) [fine](b%20c.md)
![fine](../pic.png) [fine](../../src) [fine](https://example.org/x.md) [fine](#here)
[fine](/README.md#hgb)

[gone](missing.md) [no heading](a.md#three) ![gone](pic.png) [out](../../../x)
[no heading here](#there)
";
    let broken = broken_links(Path::new("docs/guide/t.md"), page, &exists, &anchors_of);
    let expected = [
        "docs/guide/t.md:6: link `missing.md`: no file docs/guide/missing.md",
        "docs/guide/t.md:6: link `a.md#three`: no heading #three in docs/guide/a.md",
        "docs/guide/t.md:6: image `pic.png`: no file docs/guide/pic.png",
        "docs/guide/t.md:6: link `../../../x`: points outside the repository",
        "docs/guide/t.md:7: link `#there`: no heading #there in docs/guide/t.md",
    ];
    assert_eq!(broken, expected);
}

#[test]
fn github_anchors() {
    assert_eq!(
        slug("Editing the graph of a run as it trains: --edits"),
        "editing-the-graph-of-a-run-as-it-trains---edits"
    );
    assert_eq!(
        slug("How it works, and the choices made where the SPEC is silent"),
        "how-it-works-and-the-choices-made-where-the-spec-is-silent"
    );
    let page = "# Build times\n\nText.\n\n## Build times\n\n### `hgb serve` (read-only)\n";
    let found = anchors(page);
    let expected: HashSet<String> = ["build-times", "build-times-1", "hgb-serve-read-only"]
        .into_iter()
        .map(String::from)
        .collect();
    assert_eq!(found, expected);
}

#[test]
fn unlabelled_blocks_are_found() {
    let page = "# T\n\n```sh\nls\n```\n\n```\nbare\n```\n\n    indented\n";
    let found = unlabelled_code_blocks(Path::new("x.md"), page);
    assert_eq!(
        found,
        [
            "x.md:7: a fence without a language",
            "x.md:11: an indented block"
        ]
    );
}
