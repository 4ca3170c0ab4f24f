//! The built-in kitchen: the seed scene, its PDDL domain and problem and the robot's URDF, compiled into the
//! binary, so that an installed `kitchen-sim` runs its main job from any folder.
//!
//! The scene loader reads files and resolves the URDF and PDDL paths against the scene file, so the built-in
//! files are written out once, under their repository layout, to a folder the tool owns (named by a hash of
//! their contents, written whole under a temporary name and renamed into place), and loaded from there.
//! [`export`] writes them where a user wants to edit them.

use std::io;
use std::path::{Path, PathBuf};

/// The built-in files: path in the repository layout, contents.
pub const FILES: &[(&str, &str)] = &[
    ("scenes/kitchen/scene.toml", include_str!("../../scenes/kitchen/scene.toml")),
    ("scenes/kitchen/domain.pddl", include_str!("../../scenes/kitchen/domain.pddl")),
    ("scenes/kitchen/problem.pddl", include_str!("../../scenes/kitchen/problem.pddl")),
    ("assets/franka_panda/panda.urdf", include_str!("../../assets/franka_panda/panda.urdf")),
];

/// The scene file among [`FILES`].
pub const SCENE: &str = "scenes/kitchen/scene.toml";

/// FNV-1a 64 over every path and content, in [`FILES`] order.
fn digest() -> u64 {
    let mut h = crate::hash::Fnv1a::new();
    for (path, text) in FILES {
        for part in [path.as_bytes(), &[0], text.as_bytes(), &[0]] {
            h.bytes(part);
        }
    }
    h.finish()
}

/// Whether `dir` holds exactly the built-in files.
fn holds_them(dir: &Path) -> bool {
    FILES.iter().all(|(p, text)| std::fs::read_to_string(dir.join(p)).is_ok_and(|t| t == *text))
}

/// Writes [`FILES`] under `dir` (which must not exist yet: created here).
fn write_all(dir: &Path) -> io::Result<()> {
    for (p, text) in FILES {
        let path = dir.join(p);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent)?;
        }
        std::fs::write(&path, text)?;
    }
    Ok(())
}

/// The built-in scene file, written out under `cache` (e.g. `~/.cache/kitchen-sim`) if it is not there yet.
pub fn scene_in(cache: &Path) -> io::Result<PathBuf> {
    let dir = cache.join(format!("builtin-{}-{:016x}", env!("CARGO_PKG_VERSION"), digest()));
    if !holds_them(&dir) {
        let tmp = cache.join(format!(".builtin-{}.{}.part", std::process::id(), digest()));
        let _ = std::fs::remove_dir_all(&tmp);
        write_all(&tmp)?;
        if std::fs::rename(&tmp, &dir).is_err() {
            // Another process got there first, or an altered copy is in the way: use ours under its own name.
            let _ = std::fs::remove_dir_all(&tmp);
            if !holds_them(&dir) {
                let own = cache.join(format!(
                    "builtin-{}-{:016x}-{}",
                    env!("CARGO_PKG_VERSION"),
                    digest(),
                    std::process::id()
                ));
                let _ = std::fs::remove_dir_all(&own);
                write_all(&own)?;
                return Ok(own.join(SCENE));
            }
        }
    }
    Ok(dir.join(SCENE))
}

/// Writes the built-in files under `dir` in their repository layout. Refuses, writing nothing, if any of
/// them exists already. Returns the paths written.
pub fn export(dir: &Path) -> io::Result<Vec<PathBuf>> {
    let paths: Vec<PathBuf> = FILES.iter().map(|(p, _)| dir.join(p)).collect();
    if let Some(there) = paths.iter().find(|p| p.exists()) {
        return Err(io::Error::new(
            io::ErrorKind::AlreadyExists,
            format!("{} exists already (nothing was written): export into another folder", there.display()),
        ));
    }
    for ((_, text), path) in FILES.iter().zip(&paths) {
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent)?;
        }
        crate::output::atomic::write(path, text.as_bytes())?;
    }
    Ok(paths)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_builtin_scene_loads_and_is_written_once() {
        let cache = std::env::temp_dir().join(format!("ks-builtin-test-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&cache);
        let a = scene_in(&cache).unwrap();
        let scene = crate::scene::Scene::load(&a).expect("the built-in scene loads");
        assert_eq!(scene.spec.name, "kitchen");
        assert_eq!(scene_in(&cache).unwrap(), a, "the same folder is used again");
        // An altered copy is not used.
        std::fs::write(a.parent().unwrap().join("domain.pddl"), "(define").unwrap();
        let b = scene_in(&cache).unwrap();
        assert_ne!(a, b);
        assert!(holds_them(b.parent().unwrap().parent().unwrap().parent().unwrap()));
        let out = cache.join("export");
        assert_eq!(export(&out).unwrap().len(), FILES.len());
        assert!(export(&out).is_err(), "never overwrites");
        let _ = std::fs::remove_dir_all(&cache);
    }
}
