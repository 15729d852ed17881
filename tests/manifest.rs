//! The systems' manifests hold what their code does: every component a system's queries borrow
//! is named in its doc comment's `Reads:`/`Writes:` lines and in its row of the table in
//! docs/ARCHITECTURE.md, and every component it borrows mutably among the writes.

use std::collections::BTreeSet;
use std::path::Path;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn read(path: &str) -> String {
    std::fs::read_to_string(root().join(path)).unwrap()
}

fn is_ident(c: char) -> bool {
    c.is_alphanumeric() || c == '_'
}

fn words(text: &str) -> BTreeSet<String> {
    text.split(|c: char| !is_ident(c))
        .filter(|w| !w.is_empty())
        .map(str::to_string)
        .collect()
}

/// The components: the structs that derive `Component` in `files`.
fn components(files: &[&str]) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for file in files {
        let text = read(file);
        let mut derives_component = false;
        for line in text.lines().map(str::trim) {
            if line.starts_with("#[derive(") {
                derives_component |= line.contains("Component");
            } else if let Some(rest) = line.strip_prefix("pub struct ") {
                if derives_component {
                    let name: String = rest.chars().take_while(|&c| is_ident(c)).collect();
                    out.insert(name);
                }
                derives_component = false;
            } else if !line.starts_with("#[") && !line.starts_with("///") {
                derives_component = false;
            }
        }
    }
    out
}

/// The names borrowed in `code` as `&T` / `&'a T` (reads) and `&mut T` / `&'a mut T` (writes).
fn borrows(code: &str) -> (BTreeSet<String>, BTreeSet<String>) {
    let (mut reads, mut writes) = (BTreeSet::new(), BTreeSet::new());
    for (k, _) in code.match_indices('&') {
        let mut rest = &code[k + 1..];
        if let Some(r) = rest.strip_prefix('\'') {
            rest = r.trim_start_matches(is_ident).trim_start();
        }
        let written = rest.starts_with("mut ");
        if written {
            rest = rest["mut ".len()..].trim_start();
        }
        let name: String = rest.chars().take_while(|&c| is_ident(c)).collect();
        if written {
            writes.insert(name);
        } else {
            reads.insert(name);
        }
    }
    (reads, writes)
}

/// A system file's code without comments and unit tests, and its module doc comment.
fn code_and_doc(text: &str) -> (String, String) {
    let body = text.split("#[cfg(test)]").next().unwrap();
    let code = body
        .lines()
        .filter(|l| !l.trim_start().starts_with("//"))
        .collect::<Vec<_>>()
        .join("\n");
    let doc = text
        .lines()
        .filter_map(|l| l.strip_prefix("//!"))
        .collect::<Vec<_>>()
        .join("\n");
    (code, doc)
}

/// What `reads` and `writes` (the listed names) leave out of what the code borrows.
fn missing(
    code: &str,
    comps: &BTreeSet<String>,
    reads: &BTreeSet<String>,
    writes: &BTreeSet<String>,
) -> Vec<String> {
    let (r, w) = borrows(code);
    let mut out = Vec::new();
    for c in r.difference(&w).filter(|c| comps.contains(*c)) {
        if !reads.contains(c) && !writes.contains(c) {
            out.push(format!("reads {c}"));
        }
    }
    for c in w.iter().filter(|c| comps.contains(*c)) {
        if !writes.contains(c) {
            out.push(format!("writes {c}"));
        }
    }
    out
}

fn all_components() -> BTreeSet<String> {
    components(&["src/components.rs", "src/blocks.rs"])
}

#[test]
fn every_system_names_what_it_borrows_in_its_doc_comment() {
    let comps = all_components();
    let mut wrong = Vec::new();
    for entry in std::fs::read_dir(root().join("systems")).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if name == "mod.rs" {
            continue;
        }
        let (code, doc) = code_and_doc(&std::fs::read_to_string(&path).unwrap());
        let Some(at) = doc.find("Reads") else {
            wrong.push(format!("{name}: no `Reads:` line"));
            continue;
        };
        let doc = &doc[at..];
        let writes = doc
            .find("Writes")
            .map_or(BTreeSet::new(), |w| words(&doc[w..]));
        for m in missing(&code, &comps, &words(doc), &writes) {
            wrong.push(format!("{name}: {m}"));
        }
    }
    assert!(
        wrong.is_empty(),
        "manifests left behind:\n{}",
        wrong.join("\n")
    );
}

#[test]
fn the_architecture_table_names_what_each_system_borrows() {
    let comps = all_components();
    let mut wrong = Vec::new();
    let mut rows = 0;
    for line in read("docs/ARCHITECTURE.md").lines() {
        let cells: Vec<&str> = line.split('|').collect();
        // | set | `system` (when) | reads | writes |
        if cells.len() != 6 {
            continue;
        }
        let Some(name) = cells[2]
            .trim()
            .strip_prefix('`')
            .and_then(|c| c.split('`').next())
        else {
            continue;
        };
        let file = format!("systems/{name}.rs");
        if !root().join(&file).exists() {
            continue;
        }
        rows += 1;
        let (code, _) = code_and_doc(&read(&file));
        for m in missing(&code, &comps, &words(cells[3]), &words(cells[4])) {
            wrong.push(format!("{name}: {m}"));
        }
    }
    assert!(rows >= 10, "only {rows} rows of the table found");
    assert!(
        wrong.is_empty(),
        "docs/ARCHITECTURE.md left behind:\n{}",
        wrong.join("\n")
    );
}

#[test]
fn borrows_tell_reads_from_writes() {
    let (r, w) =
        borrows("type Row<'a> = (&'a Position<V>, &'a mut Density, &Mass, &mut Pressure);");
    assert_eq!(r, ["Mass", "Position"].map(String::from).into());
    assert_eq!(w, ["Density", "Pressure"].map(String::from).into());
    let comps: BTreeSet<String> = ["Mass", "Density"].map(String::from).into();
    let listed = words("Mass");
    assert_eq!(
        missing("&'a mut Density, &Mass", &comps, &listed, &listed),
        ["writes Density"]
    );
}
