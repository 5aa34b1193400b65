//! The crate's layers (README, "Architecture"): every top-level module of `src/` belongs to
//! one layer, uses only modules of its own layer or below, and no two modules reach each
//! other. Read from the source text: `crate::name` paths and `use crate::{..}` lists,
//! outside comments and `#[cfg(test)]` modules (tests may reach anything).

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// The layers, lowest first, as the README lists them.
const LAYERS: &[(&str, &[&str])] = &[
    (
        "foundations",
        &[
            "simd", "parallel", "sampling", "check", "io", "kernel", "grid",
        ],
    ),
    (
        "stages",
        &[
            "sph",
            "density",
            "pressure",
            "boundary",
            "integrate",
            "metrics",
            "morph",
            "control",
            "surface",
        ],
    ),
    ("scene format", &["scene"]),
    (
        "ECS",
        &[
            "particles",
            "messages",
            "schedule",
            "resources",
            "systems",
            "plugin",
        ],
    ),
    (
        "drivers and tools",
        &["run", "validation", "preview", "viewer"],
    ),
];

/// `src` without comments and without `#[cfg(test)] mod name { .. }` blocks.
fn code_of(src: &str) -> String {
    let no_comments: String = src
        .lines()
        .map(|l| match l.find("//") {
            Some(i) => &l[..i],
            None => l,
        })
        .collect::<Vec<_>>()
        .join("\n");
    let mut out = String::new();
    let mut rest = no_comments.as_str();
    while let Some(at) = rest.find("#[cfg(test)]") {
        out.push_str(&rest[..at]);
        let after = &rest[at + "#[cfg(test)]".len()..];
        let t = after.trim_start();
        if t.starts_with("mod ")
            && let Some(open) = t.find('{')
            && !t[..open].contains(';')
        {
            let mut depth = 0usize;
            let mut end = t.len();
            for (i, c) in t.char_indices().skip(open) {
                match c {
                    '{' => depth += 1,
                    '}' => {
                        depth -= 1;
                        if depth == 0 {
                            end = i + 1;
                            break;
                        }
                    }
                    _ => {}
                }
            }
            rest = &t[end..];
        } else {
            rest = after;
        }
    }
    out.push_str(rest);
    out
}

fn ident_at(s: &str) -> &str {
    let end = s
        .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
        .unwrap_or(s.len());
    &s[..end]
}

/// The top-level modules `code` names.
fn references(code: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for (i, _) in code.match_indices("crate::") {
        let rest = &code[i + "crate::".len()..];
        if let Some(list) = rest.strip_prefix('{') {
            let list = &list[..list.find('}').unwrap_or(list.len())];
            for item in list.split(',') {
                let name = ident_at(item.trim());
                if !name.is_empty() {
                    out.insert(name.to_string());
                }
            }
        } else {
            let name = ident_at(rest);
            if name.starts_with(|c: char| c.is_ascii_lowercase()) {
                out.insert(name.to_string());
            }
        }
    }
    out
}

fn walk(dir: &Path, files: &mut Vec<std::path::PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            walk(&p, files);
        } else if p.extension().is_some_and(|x| x == "rs") {
            files.push(p);
        }
    }
}

/// Module -> the modules it uses, over `src/` (binaries and `lib.rs` left out).
fn edges() -> BTreeMap<String, BTreeSet<String>> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    walk(&src, &mut files);
    let mut out: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for f in files {
        let rel = f.strip_prefix(&src).unwrap();
        let top = rel
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_string_lossy();
        let top = top.trim_end_matches(".rs").to_string();
        if top == "lib" || top == "bin" || f.ends_with("tests.rs") {
            continue;
        }
        let code = code_of(&std::fs::read_to_string(&f).unwrap());
        let refs = references(&code);
        let e = out.entry(top.clone()).or_default();
        e.extend(refs.into_iter().filter(|r| *r != top));
    }
    let modules: BTreeSet<String> = out.keys().cloned().collect();
    for e in out.values_mut() {
        e.retain(|r| modules.contains(r));
    }
    out
}

fn layer_of(module: &str) -> Option<usize> {
    LAYERS.iter().position(|(_, ms)| ms.contains(&module))
}

/// Every module is in exactly one layer, and every layer's modules exist.
#[test]
fn every_module_has_one_layer() {
    let e = edges();
    let missing: Vec<&String> = e.keys().filter(|m| layer_of(m).is_none()).collect();
    assert!(
        missing.is_empty(),
        "modules in no layer (add them to LAYERS and the README's Architecture): {missing:?}"
    );
    let listed: Vec<&str> = LAYERS
        .iter()
        .flat_map(|(_, ms)| ms.iter().copied())
        .collect();
    let unique: BTreeSet<&str> = listed.iter().copied().collect();
    assert_eq!(unique.len(), listed.len(), "a module is in two layers");
    let gone: Vec<&&str> = listed.iter().filter(|m| !e.contains_key(**m)).collect();
    assert!(
        gone.is_empty(),
        "LAYERS names modules that are gone: {gone:?}"
    );
}

/// No module uses one of a higher layer: the stages know nothing of the scene file, the
/// ECS resources or the plugin; the scene format nothing of the ECS.
#[test]
fn modules_use_only_their_layer_and_below() {
    let mut upward = Vec::new();
    for (m, uses) in edges() {
        let Some(lm) = layer_of(&m) else { continue };
        for u in uses {
            if let Some(lu) = layer_of(&u)
                && lu > lm
            {
                upward.push(format!(
                    "{m} ({}) uses {u} ({})",
                    LAYERS[lm].0, LAYERS[lu].0
                ));
            }
        }
    }
    assert!(upward.is_empty(), "upward imports:\n{}", upward.join("\n"));
}

/// No import cycle between top-level modules (within a layer too).
#[test]
fn no_import_cycle() {
    let e = edges();
    // Repeatedly remove modules that use no remaining module; what is left lies on or
    // behind a cycle.
    let mut left: BTreeMap<String, BTreeSet<String>> = e.clone();
    loop {
        let leaves: Vec<String> = left
            .iter()
            .filter(|(_, uses)| uses.iter().all(|u| !left.contains_key(u)))
            .map(|(m, _)| m.clone())
            .collect();
        if leaves.is_empty() {
            break;
        }
        for l in leaves {
            left.remove(&l);
        }
    }
    assert!(
        left.is_empty(),
        "modules on or behind an import cycle: {left:?}"
    );
}

/// The reader sees through the test modules it must skip, and not through other code.
#[test]
fn the_reader_skips_comments_and_test_modules_only() {
    let src = "use crate::grid::X; // crate::scene\n\
               #[cfg(test)]\nmod tests { use crate::resources::Y; fn f() { {} } }\n\
               fn g() { crate::kernel::w(); }\n\
               use crate::{density, pressure::dfsph};\n";
    let refs = references(&code_of(src));
    let want: BTreeSet<String> = ["grid", "kernel", "density", "pressure"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    assert_eq!(refs, want);
}
