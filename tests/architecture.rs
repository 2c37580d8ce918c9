//! The module graphs of `src/` and of every crate under `crates/`: no module imports another
//! that imports it back, directly or through others, the run loop depends on neither the
//! recorder nor the CLI (they are passed in), and the scenario schema stands below the physics
//! (it imports none of the world, the models, the bone or the meshes).
//!
//! The graph is read from the sources: every `crate::a::b`, `super::…`, `self::…` and
//! `child::…` path names the longest module it reaches. Test modules (`tests.rs`, the inline
//! `#[cfg(test)] mod tests { … }` at a file's end) and comments are left out.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// The crates' source folders: the bench's and each one under `crates/`.
fn crate_roots() -> Vec<std::path::PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut out = vec![root.join("src")];
    let mut crates: Vec<_> = std::fs::read_dir(root.join("crates"))
        .unwrap()
        .map(|e| e.unwrap().path().join("src"))
        .filter(|p| p.is_dir())
        .collect();
    crates.sort();
    out.extend(crates);
    out
}

/// Module path ("run::tick"; the crate root is "crate") → its source without comments and
/// test code, for the crate whose sources are in `src`.
fn modules_of(src: &Path) -> BTreeMap<String, String> {
    fn walk(dir: &Path, prefix: &[String], out: &mut BTreeMap<String, String>) {
        let mut entries: Vec<_> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        entries.sort();
        for p in entries {
            let name = p.file_stem().unwrap().to_string_lossy().into_owned();
            if p.is_dir() {
                if name == "tests" {
                    continue;
                }
                let mut pre = prefix.to_vec();
                pre.push(name);
                walk(&p, &pre, out);
            } else if p.extension().is_some_and(|x| x == "rs") {
                if name == "tests" || (prefix.is_empty() && name == "main") {
                    continue;
                }
                let mut path = prefix.to_vec();
                if name != "mod" && !(prefix.is_empty() && name == "lib") {
                    path.push(name);
                }
                let key = if path.is_empty() {
                    "crate".to_string()
                } else {
                    path.join("::")
                };
                out.insert(key, code_of(&std::fs::read_to_string(&p).unwrap()));
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(src, &[], &mut out);
    out
}

/// `text` without line comments and without an inline test module at its end.
fn code_of(text: &str) -> String {
    let text = match text.find("#[cfg(test)]\nmod tests {") {
        Some(i) => &text[..i],
        None => text,
    };
    text.lines()
        .map(|l| match l.find("//") {
            Some(i) => &l[..i],
            None => l,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// Every `ident::ident::…` path in `code` (as segments), with the character before it.
fn paths(code: &str) -> Vec<(Option<char>, Vec<String>)> {
    let chars: Vec<char> = code.chars().collect();
    let ident = |c: char| c.is_alphanumeric() || c == '_';
    let mut out = Vec::new();
    let mut i = 0;
    while i < chars.len() {
        if ident(chars[i]) && (i == 0 || !ident(chars[i - 1])) {
            let before = (i > 0).then(|| chars[i - 1]);
            let mut segs = Vec::new();
            let mut j = i;
            loop {
                let start = j;
                while j < chars.len() && ident(chars[j]) {
                    j += 1;
                }
                segs.push(chars[start..j].iter().collect::<String>());
                if j + 2 < chars.len()
                    && chars[j] == ':'
                    && chars[j + 1] == ':'
                    && ident(chars[j + 2])
                {
                    j += 2;
                } else {
                    break;
                }
            }
            // A group: `prefix::{a, b::c, d::{e, f}}` is one path per item.
            if j + 2 < chars.len() && chars[j] == ':' && chars[j + 1] == ':' && chars[j + 2] == '{'
            {
                let mut depth = 0;
                let mut k = j + 2;
                while k < chars.len() {
                    match chars[k] {
                        '{' => depth += 1,
                        '}' => {
                            depth -= 1;
                            if depth == 0 {
                                break;
                            }
                        }
                        _ => {}
                    }
                    k += 1;
                }
                let inner: String = chars[j + 3..k.min(chars.len())].iter().collect();
                for (_, item) in paths(&inner.replace(',', " , ")) {
                    let mut full = segs.clone();
                    full.extend(item);
                    out.push((before, full));
                }
                // Single names in the group (`{a, b}`) are paths of one segment more.
                for name in inner.split([',', '{', '}']) {
                    let name = name.trim();
                    if !name.is_empty() && name.chars().all(ident) {
                        let mut full = segs.clone();
                        full.push(name.to_string());
                        out.push((before, full));
                    }
                }
                i = k + 1;
                continue;
            }
            if segs.len() > 1 {
                out.push((before, segs));
            }
            i = j.max(i + 1);
        } else {
            i += 1;
        }
    }
    out
}

/// The bench's module graph (`src/`).
fn graph() -> BTreeMap<String, BTreeSet<String>> {
    graph_of(&crate_roots()[0])
}

/// The module graph of the crate in `src`: module → the modules its code refers to.
fn graph_of(src: &Path) -> BTreeMap<String, BTreeSet<String>> {
    let mods = modules_of(src);
    let known: BTreeSet<&str> = mods.keys().map(String::as_str).collect();
    let parent = |m: &str| -> String {
        match m.rfind("::") {
            Some(i) => m[..i].to_string(),
            None if m == "crate" => "crate".to_string(),
            None => "crate".to_string(),
        }
    };
    let join = |base: &str, seg: &str| -> String {
        if base == "crate" {
            seg.to_string()
        } else {
            format!("{base}::{seg}")
        }
    };
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (m, code) in &mods {
        let deps = g.entry(m.clone()).or_default();
        for (before, segs) in paths(code) {
            // `$crate::…` in a macro and a path inside another path are not references.
            if before == Some('$') {
                continue;
            }
            let (mut base, rest) = match segs[0].as_str() {
                "crate" => ("crate".to_string(), &segs[1..]),
                "self" => (m.clone(), &segs[1..]),
                "super" => {
                    let mut b = parent(m);
                    let mut k = 1;
                    while segs.get(k).is_some_and(|s| s == "super") {
                        b = parent(&b);
                        k += 1;
                    }
                    (b, &segs[k..])
                }
                // A child module named from its parent (`tick::run_observed` in run/mod.rs).
                first if known.contains(join(m, first).as_str()) => (m.clone(), &segs[..]),
                _ => continue,
            };
            for seg in rest {
                let next = join(&base, seg);
                if known.contains(next.as_str()) {
                    base = next;
                } else {
                    break;
                }
            }
            if &base != m {
                deps.insert(base);
            }
        }
    }
    g
}

/// A cycle of `g`, if any, as the modules around it.
fn find_cycle(g: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        n: &str,
        g: &BTreeMap<String, BTreeSet<String>>,
        stack: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(i) = stack.iter().position(|s| s == n) {
            let mut c = stack[i..].to_vec();
            c.push(n.to_string());
            return Some(c);
        }
        if done.contains(n) {
            return None;
        }
        stack.push(n.to_string());
        for d in g.get(n).into_iter().flatten() {
            if let Some(c) = visit(d, g, stack, done) {
                return Some(c);
            }
        }
        stack.pop();
        done.insert(n.to_string());
        None
    }
    let mut done = BTreeSet::new();
    for n in g.keys() {
        if let Some(c) = visit(n, g, &mut Vec::new(), &mut done) {
            return Some(c);
        }
    }
    None
}

#[test]
fn the_module_graph_reads_the_sources() {
    let g = graph();
    // Guards the test itself: edges it must see.
    for (from, to) in [
        ("run::tick", "run::plant"),
        ("run::plant", "world::handheld"),
        ("run", "run::tick"),
        ("record::writer", "run"),
        ("cli", "run"),
    ] {
        assert!(
            g.get(from).is_some_and(|d| d.contains(to)),
            "{from} → {to} not found; {from} → {:?}",
            g.get(from)
        );
    }
    // And a cycle where there is one.
    let mut with_cycle = g.clone();
    with_cycle
        .entry("run::plant".into())
        .or_default()
        .insert("run::tick".into());
    assert!(find_cycle(&with_cycle).is_some());
}

#[test]
fn no_module_imports_another_that_imports_it_back() {
    let roots = crate_roots();
    assert!(
        roots.len() >= 2,
        "the controller crate is read too: {roots:?}"
    );
    for src in roots {
        let g = graph_of(&src);
        assert!(g.len() > 3, "{} has modules: {g:?}", src.display());
        if let Some(c) = find_cycle(&g) {
            panic!("import cycle in {}: {}", src.display(), c.join(" → "));
        }
    }
}

#[test]
fn the_controller_crate_graph_reads_its_sources() {
    let src = &crate_roots()[1];
    let g = graph_of(src);
    for (from, to) in [("guard", "fixture"), ("teleop", "master")] {
        assert!(
            g.get(from).is_some_and(|d| d.contains(to)),
            "{from} → {to} not found in {}; {from} → {:?}",
            src.display(),
            g.get(from)
        );
    }
}

/// Every module that `root` or one of its submodules reaches, transitively.
fn reached(g: &BTreeMap<String, BTreeSet<String>>, root: &str) -> BTreeSet<String> {
    let mut seen = BTreeSet::new();
    let mut todo: Vec<String> = g
        .keys()
        .filter(|k| *k == root || k.starts_with(&format!("{root}::")))
        .cloned()
        .collect();
    while let Some(n) = todo.pop() {
        if seen.insert(n.clone()) {
            todo.extend(g.get(&n).into_iter().flatten().cloned());
        }
    }
    seen
}

/// The modules of `seen` that are `banned` or inside it.
fn inside<'a>(seen: &'a BTreeSet<String>, banned: &str) -> Vec<&'a String> {
    seen.iter()
        .filter(|m| *m == banned || m.starts_with(&format!("{banned}::")))
        .collect()
}

#[test]
fn the_scenario_schema_imports_no_physics() {
    let seen = reached(&graph(), "scenario");
    assert!(seen.contains("validate"), "the walk reaches: {seen:?}");
    for banned in ["world", "models", "bone", "mesh"] {
        let hit = inside(&seen, banned);
        assert!(hit.is_empty(), "scenario reaches {hit:?}");
    }
}

#[test]
fn the_run_loop_depends_on_neither_the_recorder_nor_the_cli() {
    let seen = reached(&graph(), "run");
    for banned in ["record", "cli", "report", "calibrate"] {
        let hit = inside(&seen, banned);
        assert!(hit.is_empty(), "run reaches {hit:?}");
    }
}

#[test]
#[ignore]
fn list_cycles() {
    let mut g = graph();
    while let Some(c) = find_cycle(&g) {
        eprintln!("cycle: {}", c.join(" → "));
        let (a, b) = (&c[c.len() - 2], &c[c.len() - 1]);
        g.get_mut(a).unwrap().remove(b);
    }
}

#[test]
fn a_run_reads_the_compiled_model_not_the_scenario() {
    // The run's modules name the scenario's types (the law's kind) but never a loaded
    // scenario, its sections or the model's provenance.
    let mods = modules_of(&crate_roots()[0]);
    let run: Vec<(&String, &String)> = mods
        .iter()
        .filter(|(m, _)| *m == "run" || m.starts_with("run::"))
        .collect();
    assert!(run.len() >= 5, "the run's modules: {:?}", run.len());
    for (m, code) in run {
        for banned in [
            "LoadedScenario",
            ".loaded()",
            ".scenario.",
            "scenario::Scenario",
        ] {
            assert!(!code.contains(banned), "{m} reads the scenario: `{banned}`");
        }
    }
}

#[test]
fn the_run_and_the_recorder_read_the_mechanisms_through_their_seam() {
    // The guard and the observers read poses through `world::Mechanism`, never a solver's
    // bodies: no rapier type or body set in the run's or the recorder's code.
    let mods = modules_of(&crate_roots()[0]);
    let readers: Vec<(&String, &String)> = mods
        .iter()
        .filter(|(m, _)| {
            ["run", "record"]
                .iter()
                .any(|p| *m == p || m.starts_with(&format!("{p}::")))
        })
        .collect();
    assert!(readers.len() >= 8, "the run's and the recorder's modules");
    for (m, code) in readers {
        for banned in [
            "rapier3d",
            "RigidBody",
            ".bodies",
            "physics.0",
            "physics.bodies",
        ] {
            assert!(
                !code.contains(banned),
                "{m} reads a solver's bodies: `{banned}`"
            );
        }
    }
}
