//! The shape of the code: the library's module graph (from its `use crate::` and `super::` paths)
//! has no cycle, at the level of files and of top-level modules; no source file is over 500
//! lines; every config default is stated once, in agreement, in the doc comments, `Default` and
//! `configs/default.toml`.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use crate::common::root;

/// Every library source file as (module path, text): `src/plan/scp.rs` is `plan::scp`,
/// `src/plan/mod.rs` is `plan`. The binary (`main.rs`, `cli/`) is not part of the library.
fn library_files() -> Vec<(String, String)> {
    fn walk(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(&p, out);
            } else if p.extension().is_some_and(|x| x == "rs") {
                out.push(p);
            }
        }
    }
    let src = root().join("src");
    let mut files = Vec::new();
    walk(&src, &mut files);
    files.sort();
    files
        .into_iter()
        .filter_map(|p| {
            let rel = p.strip_prefix(&src).unwrap().with_extension("");
            let parts: Vec<String> = rel.iter().map(|c| c.to_string_lossy().to_string()).collect();
            if parts[0] == "main" || parts[0] == "cli" || parts[0] == "lib" {
                return None;
            }
            let parts: Vec<&str> = parts.iter().map(|s| s.as_str()).filter(|s| *s != "mod").collect();
            Some((parts.join("::"), std::fs::read_to_string(&p).unwrap()))
        })
        .collect()
}

/// The code of a file without comments and without its `#[cfg(test)]` module.
fn code(text: &str) -> String {
    let text = match text.find("#[cfg(test)]") {
        Some(i) => &text[..i],
        None => text,
    };
    text.lines().map(|l| l.split("//").next().unwrap_or("")).collect::<Vec<_>>().join("\n")
}

/// The modules `module` refers to through `crate::` and `super::` paths.
fn references(module: &str, text: &str, modules: &BTreeSet<String>) -> BTreeSet<String> {
    let code = code(text);
    let mut out = BTreeSet::new();
    // Expand `use crate::a::{b, c::d}` groups into their paths first.
    let mut paths: Vec<String> = Vec::new();
    let bytes: Vec<char> = code.chars().collect();
    let mut i = 0;
    while i < bytes.len() {
        let rest: String = bytes[i..(i + 7).min(bytes.len())].iter().collect();
        if rest.starts_with("crate::") || rest.starts_with("super::") {
            // Read the path with any brace groups.
            let mut depth = 0;
            let mut j = i;
            while j < bytes.len() {
                let c = bytes[j];
                if c == '{' {
                    depth += 1;
                } else if c == '}' {
                    if depth == 0 {
                        break;
                    }
                    depth -= 1;
                } else if depth == 0 && !(c.is_alphanumeric() || c == '_' || c == ':') {
                    break;
                }
                j += 1;
            }
            let raw: String = bytes[i..j].iter().collect();
            expand(&raw, &mut paths);
            i = j;
        } else {
            i += 1;
        }
    }
    let parent: Vec<&str> = module.split("::").collect();
    for p in paths {
        let segs: Vec<&str> = p.split("::").filter(|s| !s.is_empty()).collect();
        let absolute: Vec<String> = match segs.first() {
            Some(&"crate") => segs[1..].iter().map(|s| s.to_string()).collect(),
            Some(&"super") => {
                // Each `super` is one level up from the module's path.
                let mut base: Vec<&str> = parent.clone();
                let mut k = 0;
                while segs.get(k) == Some(&"super") {
                    base.pop();
                    k += 1;
                }
                base.iter().map(|s| s.to_string()).chain(segs[k..].iter().map(|s| s.to_string())).collect()
            }
            _ => continue,
        };
        // The longest prefix that is a module.
        let mut target = None;
        for n in (1..=absolute.len()).rev() {
            let cand = absolute[..n].join("::");
            if modules.contains(&cand) {
                target = Some(cand);
                break;
            }
        }
        if let Some(t) = target {
            if t != module {
                out.insert(t);
            }
        }
    }
    out
}

/// `a::{b, c::{d, e}}` into `a::b`, `a::c::d`, `a::c::e`.
fn expand(raw: &str, out: &mut Vec<String>) {
    match raw.find('{') {
        None => out.push(raw.trim_end_matches("::").to_string()),
        Some(i) => {
            let prefix = &raw[..i];
            let inner = &raw[i + 1..raw.rfind('}').unwrap_or(raw.len())];
            let mut depth = 0;
            let mut start = 0;
            let chars: Vec<char> = inner.chars().collect();
            for (k, &c) in chars.iter().enumerate() {
                match c {
                    '{' => depth += 1,
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        let part: String = chars[start..k].iter().collect();
                        expand(&format!("{prefix}{}", part.trim()), out);
                        start = k + 1;
                    }
                    _ => {}
                }
            }
            let part: String = chars[start..].iter().collect();
            if !part.trim().is_empty() {
                expand(&format!("{prefix}{}", part.trim()), out);
            }
        }
    }
}

/// A cycle in `graph`, if any (depth-first search).
fn cycle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        n: &str,
        g: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(n.to_string(), 1);
        stack.push(n.to_string());
        for m in g.get(n).into_iter().flatten() {
            match state.get(m.as_str()).copied().unwrap_or(0) {
                1 => {
                    let i = stack.iter().position(|s| s == m).unwrap();
                    let mut c = stack[i..].to_vec();
                    c.push(m.clone());
                    return Some(c);
                }
                0 => {
                    if let Some(c) = visit(m, g, state, stack) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(n.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for n in graph.keys() {
        if state.get(n.as_str()).copied().unwrap_or(0) == 0 {
            if let Some(c) = visit(n, graph, &mut state, &mut Vec::new()) {
                return Some(c);
            }
        }
    }
    None
}

#[test]
fn the_module_graph_has_no_cycle() {
    let files = library_files();
    let modules: BTreeSet<String> = files.iter().map(|(m, _)| m.clone()).collect();
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut top: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (m, text) in &files {
        let refs = references(m, text, &modules);
        let head = m.split("::").next().unwrap().to_string();
        for r in &refs {
            let rh = r.split("::").next().unwrap().to_string();
            if rh != head {
                top.entry(head.clone()).or_default().insert(rh);
            }
        }
        graph.insert(m.clone(), refs);
    }
    assert!(graph.values().map(|s| s.len()).sum::<usize>() > 100, "the parser finds the references");
    assert!(graph["plan::scp"].contains("plan::trust") && graph["sim::closed_loop"].contains("plan"));
    assert_eq!(cycle(&graph), None, "a cycle between files");
    assert_eq!(cycle(&top), None, "a cycle between top-level modules: {top:?}");
}

#[test]
fn no_module_imports_a_module_that_imports_it_back_and_the_library_has_no_clap() {
    let files = library_files();
    let modules: BTreeSet<String> = files.iter().map(|(m, _)| m.clone()).collect();
    let lib = std::fs::read_to_string(root().join("src/lib.rs")).unwrap();
    assert!(!lib.contains("clap"), "src/lib.rs: the library does not use clap");
    let mut edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (m, text) in &files {
        assert!(!text.contains("clap"), "{m}: the library does not use clap");
        edges.insert(m.clone(), references(m, text, &modules));
    }
    assert!(edges["risk::scores"].contains("risk::mc_risk"), "the parser sees imports");
    for (a, targets) in &edges {
        for b in targets {
            assert!(!edges.get(b).is_some_and(|t| t.contains(a)), "{a} and {b} import each other");
        }
    }
}

#[test]
fn no_source_file_is_over_500_lines() {
    let mut long = vec![];
    let src = root().join("src");
    let mut stack = vec![src];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "rs") {
                let n = std::fs::read_to_string(&p).unwrap().lines().count();
                if n > 500 {
                    long.push(format!("{} ({n} lines)", p.display()));
                }
            }
        }
    }
    assert!(long.is_empty(), "{long:?}");
}

/// Every `(key path, default text)` the config sources state in their field docs ("Default X").
fn documented_defaults() -> Vec<(String, String)> {
    let sections = [
        ("FieldParams", "field"),
        ("MafParams", "field.maf"),
        ("VrfParams", "field.vrf"),
        ("RpfParams", "field.rpf"),
        ("Ablation", "field.ablation"),
        ("PredictionParams", "prediction"),
        ("GridParams", "grid"),
        ("VehicleParams", "vehicle"),
        ("PlanParams", "plan"),
        ("RiskParams", "risk"),
        ("CommonRoadParams", "commonroad"),
    ];
    let mut out = Vec::new();
    for e in std::fs::read_dir(root().join("src/config")).unwrap() {
        let text = std::fs::read_to_string(e.unwrap().path()).unwrap();
        let mut section = None;
        let mut doc = String::new();
        for line in text.lines() {
            let l = line.trim();
            if let Some(name) = l.strip_prefix("pub struct ").and_then(|r| r.strip_suffix(" {")) {
                section = sections.iter().find(|(s, _)| *s == name).map(|(_, p)| *p);
                doc.clear();
            } else if let Some(d) = l.strip_prefix("///") {
                doc.push_str(d.trim());
                doc.push(' ');
            } else if l == "}" {
                section = None;
            } else if let (Some(sec), Some(field)) = (section, l.strip_prefix("pub ").and_then(|r| r.split(':').next()))
            {
                let ty = l.split(':').nth(1).unwrap_or("").trim().trim_end_matches(',');
                if !ty.ends_with("Params") && ty != "Ablation" {
                    out.push((format!("{sec}.{field}"), doc.clone()));
                }
                doc.clear();
            } else if !l.starts_with('#') {
                doc.clear();
            }
        }
    }
    out
}

/// The value text after "Default " in a doc comment (up to a source in parentheses or the end).
fn default_text(doc: &str) -> Option<String> {
    let i = doc.find("Default ")?;
    let rest = &doc[i + 8..];
    let end = rest.find(" (").unwrap_or(rest.len());
    let v = rest[..end].trim().trim_end_matches('.');
    // A sentence may follow the value.
    let v = v.split(". ").next().unwrap_or(v);
    Some(v.trim().to_string())
}

fn lookup<'a>(v: &'a toml::Value, path: &str) -> Option<&'a toml::Value> {
    path.split('.').try_fold(v, |v, k| v.get(k))
}

fn matches(text: &str, v: &toml::Value) -> bool {
    match v {
        toml::Value::Float(f) => text.parse::<f64>().is_ok_and(|t| (t - f).abs() <= 1e-12 * f.abs().max(1e-300)),
        toml::Value::Integer(i) => text.parse::<i64>().is_ok_and(|t| t == *i),
        toml::Value::Boolean(b) => text == b.to_string(),
        toml::Value::String(s) => text == s,
        toml::Value::Array(a) => {
            let inner = text.trim_start_matches('[').trim_end_matches(']');
            let parts: Vec<&str> = inner.split(',').map(str::trim).collect();
            parts.len() == a.len() && parts.iter().zip(a).all(|(p, v)| matches(p, v))
        }
        toml::Value::Table(t) => {
            // "name value, name value, ...".
            let pairs: Vec<(&str, &str)> = text
                .split(',')
                .filter_map(|p| {
                    let mut it = p.split_whitespace();
                    Some((it.next()?, it.next()?))
                })
                .collect();
            pairs.len() == t.len() && pairs.iter().all(|(k, val)| t.get(*k).is_some_and(|v| matches(val, v)))
        }
        _ => false,
    }
}

/// Every leaf key path of a TOML table.
fn leaves(v: &toml::Value, prefix: &str, out: &mut BTreeSet<String>) {
    match v {
        toml::Value::Table(t) => {
            for (k, v) in t {
                let p = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                leaves(v, &p, out);
            }
        }
        _ => {
            out.insert(prefix.to_string());
        }
    }
}

#[test]
fn every_default_is_stated_once_and_they_agree() {
    let defaults = toml::Value::try_from(planner::Config::default()).unwrap();
    let documented = documented_defaults();
    assert!(documented.len() > 90, "{} documented fields", documented.len());
    let mut missing = vec![];
    let mut wrong = vec![];
    for (path, doc) in &documented {
        let Some(v) = lookup(&defaults, path) else {
            wrong.push(format!("{path}: no such key"));
            continue;
        };
        match default_text(doc) {
            None => missing.push(path.clone()),
            Some(t) if !matches(&t, v) => wrong.push(format!("{path}: doc says `{t}`, Default is {v}")),
            _ => {}
        }
    }
    assert!(missing.is_empty(), "fields whose doc states no default: {missing:?}");
    assert!(wrong.is_empty(), "{wrong:#?}");
    // Every key is documented, and configs/default.toml states every key explicitly.
    let mut keys = BTreeSet::new();
    leaves(&defaults, "", &mut keys);
    let doc_keys: BTreeSet<String> = documented.iter().map(|(p, _)| p.clone()).collect();
    let undocumented: Vec<_> = keys.iter().filter(|k| !doc_keys.iter().any(|d| k.starts_with(d.as_str()))).collect();
    assert!(undocumented.is_empty(), "{undocumented:?}");
    let file: toml::Value = toml::from_str(planner::config::DEFAULT_TOML).unwrap();
    let mut file_keys = BTreeSet::new();
    leaves(&file, "", &mut file_keys);
    assert_eq!(file_keys, keys, "configs/default.toml lists exactly the config's keys");
}
