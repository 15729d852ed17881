//! The top-level modules form layers: following every `crate::` path of the library's code
//! (comments and unit tests left out) from one top-level module to another finds no circle.
//! `testing`, the unit tests' shared worlds, is the one module outside the layers.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// The top-level module a file belongs to.
fn module_of(root: &Path, file: &Path) -> String {
    let rel = file.strip_prefix(root).unwrap();
    let mut parts = rel
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned());
    let first = parts.next().unwrap();
    if first == "systems" {
        return first;
    }
    let second = parts.next().unwrap();
    second.trim_end_matches(".rs").to_string()
}

/// A file's code without its comments and its unit-test module.
fn code(text: &str) -> String {
    let text = text.split("#[cfg(test)]").next().unwrap();
    text.lines()
        .filter(|l| !l.trim_start().starts_with("//"))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The top-level names `text` reaches through `crate::name` and `crate::{name, ...}`.
fn reached(text: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for (k, _) in text.match_indices("crate::") {
        let rest = &text[k + "crate::".len()..];
        if let Some(group) = rest.strip_prefix('{') {
            let group = &group[..group.find('}').unwrap_or(group.len())];
            for item in group.split(',') {
                let name = item.trim().split("::").next().unwrap_or("").trim();
                if !name.is_empty() && name != "self" {
                    out.insert(name.to_string());
                }
            }
        } else {
            let end = rest
                .find(|c: char| !(c.is_alphanumeric() || c == '_'))
                .unwrap_or(rest.len());
            out.insert(rest[..end].to_string());
        }
    }
    out
}

fn files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// Every edge between top-level modules, with a file that makes it.
fn graph() -> BTreeMap<String, BTreeMap<String, String>> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut all = Vec::new();
    files(&root.join("src"), &mut all);
    files(&root.join("systems"), &mut all);
    let modules: BTreeSet<String> = all.iter().map(|f| module_of(root, f)).collect();
    let mut edges: BTreeMap<String, BTreeMap<String, String>> = BTreeMap::new();
    for file in &all {
        let from = module_of(root, file);
        if ["lib", "main", "render_command", "testing"].contains(&from.as_str()) {
            continue;
        }
        let text = code(&std::fs::read_to_string(file).unwrap());
        for to in reached(&text) {
            if to != from && modules.contains(&to) && to != "testing" {
                let shown = file.strip_prefix(root).unwrap().display().to_string();
                edges
                    .entry(from.clone())
                    .or_default()
                    .entry(to)
                    .or_insert(shown);
            }
        }
    }
    edges
}

/// A circle through `node`, if the walk from it finds one.
fn circle(
    node: &str,
    edges: &BTreeMap<String, BTreeMap<String, String>>,
    path: &mut Vec<String>,
    done: &mut BTreeSet<String>,
) -> Option<Vec<String>> {
    if let Some(k) = path.iter().position(|p| p == node) {
        let mut c = path[k..].to_vec();
        c.push(node.to_string());
        return Some(c);
    }
    if done.contains(node) {
        return None;
    }
    path.push(node.to_string());
    for next in edges.get(node).into_iter().flat_map(|e| e.keys()) {
        if let Some(c) = circle(next, edges, path, done) {
            return Some(c);
        }
    }
    path.pop();
    done.insert(node.to_string());
    None
}

#[test]
fn the_top_level_modules_have_no_circle() {
    let edges = graph();
    let mut done = BTreeSet::new();
    for node in edges.keys() {
        if let Some(c) = circle(node, &edges, &mut Vec::new(), &mut done) {
            let steps: Vec<String> = c
                .windows(2)
                .map(|w| format!("{} -> {} ({})", w[0], w[1], edges[&w[0]][&w[1]]))
                .collect();
            panic!("the modules form a circle:\n{}", steps.join("\n"));
        }
    }
}

#[test]
fn the_scenario_is_a_top_layer() {
    let edges = graph();
    let below: Vec<&String> = edges
        .iter()
        .filter(|(from, to)| {
            !["run", "verify", "render_command"].contains(&from.as_str())
                && to.contains_key("scenario")
        })
        .map(|(from, _)| from)
        .collect();
    assert!(
        below.is_empty(),
        "modules below the scenario import it: {below:?}"
    );
}

#[test]
fn a_circle_is_found() {
    let mut edges = BTreeMap::new();
    for (a, b) in [("a", "b"), ("b", "c"), ("c", "a"), ("c", "d")] {
        edges
            .entry(a.to_string())
            .or_insert_with(BTreeMap::new)
            .insert(b.to_string(), String::new());
    }
    let c = circle("a", &edges, &mut Vec::new(), &mut BTreeSet::new());
    assert_eq!(c.unwrap(), ["a", "b", "c", "a"]);
    edges.get_mut("c").unwrap().remove("a");
    assert!(circle("a", &edges, &mut Vec::new(), &mut BTreeSet::new()).is_none());
}
