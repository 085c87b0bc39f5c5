//! The library's modules form layers: no two sibling modules name each other, directly or
//! through other siblings. Each `crate::a::b…` or `super::b…` path in a module's code
//! (comments and its `#[cfg(test)]` tail left out) is an edge to the deepest module it
//! names; an edge between two modules counts between their children of the deepest common
//! ancestor.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

type Module = Vec<String>;

/// Every module under `src/` with its code (comments and the `#[cfg(test)]` tail removed).
fn modules(dir: &Path, prefix: &Module, out: &mut BTreeMap<Module, String>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_stem().unwrap().to_string_lossy().to_string();
        let mut module = prefix.clone();
        if path.is_dir() {
            module.push(name);
            modules(&path, &module, out);
            continue;
        }
        if path.extension().is_none_or(|e| e != "rs") {
            continue;
        }
        if name != "mod" && name != "lib" {
            module.push(name);
        }
        let text = std::fs::read_to_string(&path).unwrap();
        let code = text.split("#[cfg(test)]").next().unwrap_or("");
        let code: String = code
            .lines()
            .map(|l| l.split("//").next().unwrap_or(""))
            .collect::<Vec<_>>()
            .join("\n");
        out.insert(module, code);
    }
}

/// The modules named by `crate::…` and `super::…` paths in `module`'s `code`, resolved to
/// ones that exist.
fn targets(module: &Module, code: &str, known: &BTreeMap<Module, String>) -> BTreeSet<Module> {
    let mut found = BTreeSet::new();
    let starts = code
        .match_indices("crate::")
        .chain(code.match_indices("super::"));
    for (at, root) in starts {
        if code[..at].ends_with("::") {
            continue;
        }
        let rest = &code[at + root.len()..];
        let mut target: Module = match root {
            "crate::" => vec![],
            _ => module[..module.len().saturating_sub(1)].to_vec(),
        };
        let path: Vec<String> = rest
            .split(|c: char| !(c.is_alphanumeric() || c == '_' || c == ':'))
            .next()
            .unwrap_or("")
            .split("::")
            .filter(|s| !s.is_empty())
            .map(str::to_string)
            .collect();
        target.extend(path);
        while !target.is_empty() && !known.contains_key(&target) {
            target.pop();
        }
        if !target.is_empty() {
            found.insert(target);
        }
    }
    found
}

/// Whether `from` reaches `to` in `graph`.
fn reaches(graph: &BTreeMap<Module, BTreeSet<Module>>, from: &Module, to: &Module) -> bool {
    let mut seen = BTreeSet::new();
    let mut stack = vec![from.clone()];
    while let Some(m) = stack.pop() {
        if &m == to {
            return true;
        }
        if seen.insert(m.clone()) {
            stack.extend(graph.get(&m).into_iter().flatten().cloned());
        }
    }
    false
}

#[test]
fn no_two_sibling_modules_import_each_other() {
    let mut known = BTreeMap::new();
    modules(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("src"),
        &vec![],
        &mut known,
    );
    assert!(known.len() > 50, "found only {} modules", known.len());
    let mut graph: BTreeMap<Module, BTreeSet<Module>> = BTreeMap::new();
    for (module, code) in &known {
        for target in targets(module, code, &known) {
            let common = module
                .iter()
                .zip(&target)
                .take_while(|(a, b)| a == b)
                .count();
            if common < module.len() && common < target.len() {
                let (a, b) = (module[..=common].to_vec(), target[..=common].to_vec());
                graph.entry(a).or_default().insert(b);
            }
        }
    }
    let circles: Vec<String> = graph
        .iter()
        .flat_map(|(a, bs)| bs.iter().map(move |b| (a, b)))
        .filter(|(a, b)| a < b && reaches(&graph, b, a))
        .map(|(a, b)| format!("{} <-> {}", a.join("::"), b.join("::")))
        .collect();
    assert!(circles.is_empty(), "import circles: {circles:?}");
}
