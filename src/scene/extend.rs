//! Scene inheritance: a scene file may start from another one and state only what differs.
//!
//! ```toml
//! extends = "../kitchen/scene.toml"   # relative to this file
//! name = "kitchen-drawer-open"
//! [[drawer]]
//! name = "indigo_drawer"              # an entry of the base scene, by name: the fields given here replace its own
//! open = 0.2
//! [pddl]
//! problem = "problem.pddl"            # relative to this file; `domain` stays the base scene's
//! ```
//!
//! Rules: top-level tables (`[sim]`, `[robot]`, `[pddl]`, ...) merge key by key, recursively; the entries of
//! `[[fixture]]`, `[[drawer]]`, `[[object]]` and `[[place]]` merge by `name` (a given field replaces the base's
//! field whole, and an object's `size` and `shape` replace each other; a new name adds an entry); any other
//! value replaces the base's. Paths written in the base scene
//! keep pointing where they pointed. Chains of `extends` are followed up to a depth of 8.

use std::path::{Path, PathBuf};

use toml::{Table, Value};

use super::SceneError;

/// Arrays of tables whose entries merge by name.
const NAMED: [&str; 4] = ["fixture", "drawer", "object", "place"];
/// Path-valued fields (table path, key), resolved against the file that writes them.
const PATHS: [(&[&str], &str); 3] = [(&["robot"], "urdf"), (&["pddl"], "domain"), (&["pddl"], "problem")];
const MAX_DEPTH: usize = 8;

/// Parses `text` (the file at `path`) into a table with every `extends` applied. Returns the table and the base
/// files it drew on, nearest first (none when the scene extends nothing).
pub(super) fn load_table(text: &str, path: &Path) -> Result<(Table, Vec<PathBuf>), SceneError> {
    load_inner(text, path, 0)
}

fn parse(text: &str, path: &Path) -> Result<Table, SceneError> {
    text.parse::<Table>()
        .map_err(|e| SceneError::Parse { path: path.to_path_buf(), message: e.to_string().trim_end().to_string() })
}

fn load_inner(text: &str, path: &Path, depth: usize) -> Result<(Table, Vec<PathBuf>), SceneError> {
    let mut table = parse(text, path)?;
    let Some(extends) = table.remove("extends") else {
        return Ok((table, Vec::new()));
    };
    let invalid = |reason: String| SceneError::Invalid { path: path.to_path_buf(), field: "extends".into(), reason };
    let Value::String(base_rel) = extends else {
        return Err(invalid(format!("must be a path to another scene file, not a {}", extends.type_str())));
    };
    if depth >= MAX_DEPTH {
        return Err(invalid(format!("more than {MAX_DEPTH} levels of `extends` (is there a cycle?)")));
    }
    let dir = path.parent().unwrap_or_else(|| Path::new("."));
    let base_path = dir.join(&base_rel);
    let base_text = std::fs::read_to_string(&base_path)
        .map_err(|e| invalid(format!("cannot read the base scene {}: {e}", base_path.display())))?;
    let (mut base, mut chain) = load_inner(&base_text, &base_path, depth + 1)?;
    // The base's paths, re-expressed relative to this file.
    let base_dir = Path::new(&base_rel).parent().unwrap_or_else(|| Path::new("")).to_path_buf();
    for (tables, key) in PATHS {
        if let Some(Value::String(p)) = lookup_mut(&mut base, tables).and_then(|t| t.get_mut(key))
            && !Path::new(p.as_str()).is_absolute()
        {
            *p = base_dir.join(p.as_str()).to_string_lossy().into_owned();
        }
    }
    merge_top(&mut base, table, path)?;
    chain.insert(0, base_path);
    Ok((base, chain))
}

fn lookup_mut<'a>(t: &'a mut Table, tables: &[&str]) -> Option<&'a mut Table> {
    let mut cur = t;
    for k in tables {
        cur = cur.get_mut(*k)?.as_table_mut()?;
    }
    Some(cur)
}

fn merge_top(base: &mut Table, over: Table, path: &Path) -> Result<(), SceneError> {
    for (k, v) in over {
        if NAMED.contains(&k.as_str()) {
            let Value::Array(entries) = v else {
                return Err(SceneError::Invalid {
                    path: path.to_path_buf(),
                    field: k,
                    reason: "must be an array of tables ([[...]])".into(),
                });
            };
            let list = base.entry(k.clone()).or_insert_with(|| Value::Array(Vec::new()));
            let Value::Array(list) = list else {
                return Err(SceneError::Invalid {
                    path: path.to_path_buf(),
                    field: k,
                    reason: "the base scene has it as a non-array".into(),
                });
            };
            for (i, e) in entries.into_iter().enumerate() {
                let Value::Table(e) = e else {
                    return Err(SceneError::Invalid {
                        path: path.to_path_buf(),
                        field: format!("{k}[{i}]"),
                        reason: "must be a table".into(),
                    });
                };
                let Some(name) = e.get("name").and_then(|n| n.as_str()).map(str::to_string) else {
                    return Err(SceneError::Invalid {
                        path: path.to_path_buf(),
                        field: format!("{k}[{i}].name"),
                        reason: "missing: entries of an extending scene are matched by name".into(),
                    });
                };
                match list.iter_mut().find(|x| x.get("name").and_then(|n| n.as_str()) == Some(name.as_str())) {
                    Some(Value::Table(existing)) => {
                        // An object's `size` (a box) and `shape` are alternatives: giving one drops the other.
                        if k == "object" {
                            for (a, b) in [("size", "shape"), ("shape", "size")] {
                                if e.contains_key(a) {
                                    existing.remove(b);
                                }
                            }
                        }
                        for (f, fv) in e {
                            existing.insert(f, fv);
                        }
                    }
                    _ => list.push(Value::Table(e)),
                }
            }
        } else {
            match (base.get_mut(&k), v) {
                (Some(Value::Table(b)), Value::Table(o)) => merge_tables(b, o),
                (_, v) => {
                    base.insert(k, v);
                }
            }
        }
    }
    Ok(())
}

fn merge_tables(base: &mut Table, over: Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(Value::Table(b)), Value::Table(o)) => merge_tables(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn named_entries_merge_and_paths_follow_the_base() {
        let dir = std::env::temp_dir().join(format!("kitchen-sim-extend-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("base")).unwrap();
        std::fs::write(
            dir.join("base/scene.toml"),
            "name = \"b\"\n[robot]\nurdf = \"../robot.urdf\"\n[[object]]\nname = \"a\"\nmass = 1.0\nsize = [1.0, 1.0, 1.0]\n",
        )
        .unwrap();
        let child = "extends = \"base/scene.toml\"\nname = \"c\"\n[[object]]\nname = \"a\"\nmass = 2.0\n[[object]]\nname = \"n\"\nmass = 3.0\n";
        let (t, chain) = load_table(child, &dir.join("child.toml")).unwrap();
        assert_eq!(chain, vec![dir.join("base/scene.toml")]);
        assert_eq!(t["name"].as_str(), Some("c"));
        assert_eq!(t["robot"]["urdf"].as_str(), Some("base/../robot.urdf"));
        let objs = t["object"].as_array().unwrap();
        assert_eq!(objs.len(), 2);
        assert_eq!(objs[0]["mass"].as_float(), Some(2.0));
        assert!(objs[0].get("size").is_some());
        assert_eq!(objs[1]["name"].as_str(), Some("n"));
        let cyc = dir.join("cycle.toml");
        std::fs::write(&cyc, "extends = \"cycle.toml\"\n").unwrap();
        let e = load_table("extends = \"cycle.toml\"\n", &cyc).unwrap_err();
        assert!(e.to_string().contains("levels of `extends`"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
