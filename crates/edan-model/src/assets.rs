//! Where the packaged assets are: the URDF, the configuration, scenes, scenarios and tasks
//! that `edan demo`, `edan sim run door` and `edan_wbc.Model()` use when no file is given.
//!
//! In order:
//! 1. `$EDAN_ASSETS`, a directory laid out as the repository's `assets/` (an installation that
//!    keeps its own copy, or a developer trying edited files without a rebuild);
//! 2. the tree embedded in the running program ([`embed`], called by `edan` and the Python
//!    module at start), unpacked once into `$XDG_CACHE_HOME/edan/assets-<digest>` (else
//!    `~/.cache/edan/…`, else a private `/tmp/edan-cache-<uid>/assets-<digest>`) and compared byte
//!    for byte with the embedded copy whenever a process first asks, so an edited or damaged
//!    cache is unpacked again and never used;
//! 3. the source tree the library was built from (its tests, and programs that embed
//!    nothing).
//!
//! Files named by path always take precedence ([`find`]): a name is looked up here only when
//! no such file exists. The scenes name the URDF and the scenarios their scene relative to
//! themselves, so an unpacked tree is used exactly like a checkout's `assets/`.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The packaged files could not be found or used.
#[derive(Clone, Debug, thiserror::Error)]
pub enum AssetError {
    /// The embedded tree could not be written where it is unpacked.
    #[error(
        "edan's packaged assets could not be unpacked into {dir}: {what} (set XDG_CACHE_HOME to a writable directory, or EDAN_ASSETS to a directory holding the assets)"
    )]
    Unpack {
        /// The directory.
        dir: String,
        /// What failed.
        what: String,
    },
    /// `$EDAN_ASSETS` is not a usable directory.
    #[error("EDAN_ASSETS={dir}: {what}")]
    Env {
        /// The directory named.
        dir: String,
        /// What is wrong with it.
        what: String,
    },
    /// No packaged tree: nothing embedded, no source tree, no `$EDAN_ASSETS`.
    #[error("no packaged assets: this program embeds none, its source tree {0} is gone and EDAN_ASSETS is not set")]
    Missing(String),
    /// A path (it has a directory part) to no file.
    #[error("{0}: no such file")]
    NoFile(String),
    /// A path to a directory where a file was asked for.
    #[error("{0}: a directory, not a {1} file")]
    Directory(String, &'static str),
    /// A name that is neither a file nor a packaged asset.
    #[error("{arg}: no such file, and no packaged {kind} of that name (packaged: {available})")]
    Unknown {
        /// What was asked for.
        arg: String,
        /// Scenario, scene, task.
        kind: &'static str,
        /// The packaged names of that kind.
        available: String,
    },
}

/// What a name may refer to: the subdirectory of the tree holding it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// `scenarios/<name>.toml`.
    Scenario,
    /// `scenes/<name>.toml`.
    Scene,
    /// `tasks/<name>.toml`.
    Task,
}

impl Kind {
    fn dir(self) -> &'static str {
        match self {
            Kind::Scenario => "scenarios",
            Kind::Scene => "scenes",
            Kind::Task => "tasks",
        }
    }
    fn noun(self) -> &'static str {
        match self {
            Kind::Scenario => "scenario",
            Kind::Scene => "scene",
            Kind::Task => "task",
        }
    }
}

type Tree = (&'static [(&'static str, &'static [u8])], &'static str);

static EMBEDDED: OnceLock<Tree> = OnceLock::new();
static ROOT: OnceLock<Result<(PathBuf, &'static str), AssetError>> = OnceLock::new();

/// Hand the program's embedded tree (files relative to `assets/`, and their digest) to the
/// resolver. Call before anything asks for an asset; a second call, or one after the root was
/// resolved, changes nothing.
pub fn embed(tree: Tree) {
    let _ = EMBEDDED.set(tree);
}

fn source_tree() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets")
}

/// The directories the embedded tree may be unpacked under (each gets `assets-<digest>`), in
/// order of preference, and whether each is the shared-/tmp fallback (which must be private).
fn cache_bases() -> Vec<(PathBuf, bool)> {
    let abs = |v: std::ffi::OsString| Some(PathBuf::from(v)).filter(|p| p.is_absolute());
    let mut v = Vec::new();
    if let Some(d) = std::env::var_os("XDG_CACHE_HOME").and_then(abs) {
        v.push((d.join("edan"), false));
    }
    if let Some(h) = std::env::var_os("HOME").and_then(abs).filter(|h| h.is_dir()) {
        v.push((h.join(".cache/edan"), false));
    }
    // SAFETY: geteuid has no preconditions.
    // Not the runtime directory's fallback (`/tmp/edan-<uid>`, which may be shared with a group).
    v.push((PathBuf::from(format!("/tmp/edan-cache-{}", unsafe { libc::geteuid() })), true));
    v
}

/// A shared /tmp: the directory must be this user's own and private, else another user could
/// have planted a URDF there.
fn private_tmp(d: &Path) -> Result<(), String> {
    use std::os::unix::fs::{MetadataExt, PermissionsExt};
    match std::fs::create_dir(d) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(e) => return Err(e.to_string()),
    }
    // SAFETY: geteuid has no preconditions.
    let uid = unsafe { libc::geteuid() };
    let m = std::fs::symlink_metadata(d).map_err(|e| e.to_string())?;
    if !m.is_dir() || m.uid() != uid {
        return Err(format!("it is not a directory owned by uid {uid}"));
    }
    if m.mode() & 0o077 != 0 {
        std::fs::set_permissions(d, std::fs::Permissions::from_mode(0o700)).map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// Whether `dir` holds exactly the embedded files' bytes (extra files are allowed).
fn holds(dir: &Path, files: &[(&str, &[u8])]) -> bool {
    files.iter().all(|(rel, bytes)| std::fs::read(dir.join(rel)).is_ok_and(|b| b == *bytes))
}

fn unpack(files: &[(&str, &[u8])], digest: &str) -> Result<PathBuf, AssetError> {
    let mut last = None;
    for (base, shared_tmp) in cache_bases() {
        match unpack_into(&base, shared_tmp, files, digest) {
            Ok(d) => return Ok(d),
            Err(e) => last = Some(e),
        }
    }
    Err(last.expect("at least the /tmp candidate"))
}

fn unpack_into(base: &Path, shared_tmp: bool, files: &[(&str, &[u8])], digest: &str) -> Result<PathBuf, AssetError> {
    let dir = base.join(format!("assets-{digest}"));
    let err = |what: String| AssetError::Unpack { dir: dir.display().to_string(), what };
    if shared_tmp {
        private_tmp(base).map_err(|what| AssetError::Unpack { dir: base.display().to_string(), what })?;
    }
    if holds(&dir, files) {
        return Ok(dir);
    }
    std::fs::create_dir_all(base).map_err(|e| err(e.to_string()))?;
    // Written beside the target and renamed into place, so a concurrent process (a sweep's
    // workers) sees either no tree or a whole one.
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos());
    let tmp = base.join(format!(".assets-{digest}-{}-{nanos}", std::process::id()));
    let write = || -> std::io::Result<()> {
        for (rel, bytes) in files {
            let p = tmp.join(rel);
            if let Some(parent) = p.parent() {
                std::fs::create_dir_all(parent)?;
            }
            std::fs::write(p, bytes)?;
        }
        Ok(())
    };
    if let Err(e) = write() {
        let _ = std::fs::remove_dir_all(&tmp);
        return Err(err(e.to_string()));
    }
    if std::fs::rename(&tmp, &dir).is_err() {
        // The target exists: a stale or edited copy (replace it), or another process's whole one.
        if holds(&dir, files) {
            let _ = std::fs::remove_dir_all(&tmp);
            return Ok(dir);
        }
        let old = base.join(format!(".stale-{digest}-{}-{nanos}", std::process::id()));
        let moved = std::fs::rename(&dir, &old).map_err(|e| err(format!("replacing a copy that differs: {e}")));
        let _ = std::fs::remove_dir_all(&old);
        if let Err(e) = moved.and_then(|_| std::fs::rename(&tmp, &dir).map_err(|e| err(e.to_string()))) {
            let _ = std::fs::remove_dir_all(&tmp);
            if holds(&dir, files) {
                return Ok(dir);
            }
            return Err(e);
        }
    }
    Ok(dir)
}

fn resolve() -> Result<(PathBuf, &'static str), AssetError> {
    if let Some(v) = std::env::var_os("EDAN_ASSETS") {
        let d = PathBuf::from(&v);
        let env = |what: &str| AssetError::Env { dir: d.display().to_string(), what: what.into() };
        if !d.is_dir() {
            return Err(env("not a directory"));
        }
        if !d.join("edan.toml").is_file() || !d.join("edan.urdf").is_file() {
            return Err(env("holds no edan.toml and edan.urdf (it is laid out as the repository's assets/)"));
        }
        return Ok((d, "EDAN_ASSETS"));
    }
    if let Some((files, digest)) = EMBEDDED.get() {
        return Ok((unpack(files, digest)?, "embedded in this program"));
    }
    let src = source_tree();
    if src.join("edan.toml").is_file() {
        return Ok((src, "the source tree"));
    }
    Err(AssetError::Missing(src.display().to_string()))
}

fn resolved() -> Result<&'static (PathBuf, &'static str), AssetError> {
    ROOT.get_or_init(resolve).as_ref().map_err(Clone::clone)
}

/// The packaged tree's directory.
pub fn root() -> Result<&'static Path, AssetError> {
    resolved().map(|(p, _)| p.as_path())
}

/// Where the packaged tree came from: `EDAN_ASSETS`, "embedded in this program" or "the
/// source tree" (for `edan --version`-style reports and error messages).
pub fn origin() -> Result<&'static str, AssetError> {
    resolved().map(|(_, o)| *o)
}

/// A packaged file by its path relative to `assets/` (`"edan.urdf"`, `"scenes/door.toml"`).
pub fn path(rel: &str) -> Result<PathBuf, AssetError> {
    root().map(|r| r.join(rel))
}

/// The packaged names of a kind (file stems under its directory), sorted.
pub fn names(kind: Kind) -> Vec<String> {
    let Ok(dir) = path(kind.dir()) else { return Vec::new() };
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .filter_map(|e| {
                    let p = e.path();
                    (p.extension().is_some_and(|x| x == "toml")).then(|| p.file_stem().map(|s| s.to_string_lossy().into_owned())).flatten()
                })
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

/// A file argument: the file itself when it exists (paths take precedence), else, when it is a
/// bare name (no directory part; `.toml` optional), the packaged one of that kind.
pub fn find(kind: Kind, arg: &Path) -> Result<PathBuf, AssetError> {
    // A file wins; a directory of the same name as a packaged asset (`edan sweep --record
    // door` makes one) does not hide it.
    if arg.exists() && !arg.is_dir() {
        return Ok(arg.to_path_buf());
    }
    let unknown = || AssetError::Unknown { arg: arg.display().to_string(), kind: kind.noun(), available: names(kind).join(", ") };
    let bare = arg.components().count() == 1 && arg.file_name().is_some();
    if !bare && arg.is_dir() {
        return Err(AssetError::Directory(arg.display().to_string(), kind.noun()));
    }
    if !bare {
        return Err(AssetError::NoFile(arg.display().to_string()));
    }
    let stem = arg.to_string_lossy();
    let stem = stem.strip_suffix(".toml").unwrap_or(&stem);
    let p = path(&format!("{}/{stem}.toml", kind.dir()))?;
    if p.is_file() { Ok(p) } else { Err(unknown()) }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TREE: &[(&str, &[u8])] = &[("edan.toml", b"[daemon]\n"), ("edan.urdf", b"<robot/>"), ("scenes/a.toml", b"x = 1\n")];

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("edan-assets-test-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn unpacks_the_tree_and_replaces_an_edited_or_partial_copy() {
        let base = scratch("edit");
        let dir = unpack_into(&base, false, TREE, "d1").unwrap();
        assert_eq!(dir, base.join("assets-d1"));
        assert!(holds(&dir, TREE));
        // A user edits the cached copy, another file is lost: the next process unpacks anew.
        std::fs::write(dir.join("edan.urdf"), b"<robot name='evil'/>").unwrap();
        std::fs::remove_file(dir.join("scenes/a.toml")).unwrap();
        assert!(!holds(&dir, TREE));
        assert_eq!(unpack_into(&base, false, TREE, "d1").unwrap(), dir);
        assert!(holds(&dir, TREE));
        assert_eq!(std::fs::read_dir(&base).unwrap().count(), 1, "no temporary or stale directory is left behind");
        std::fs::remove_dir_all(&base).unwrap();
    }

    #[test]
    fn concurrent_processes_see_one_whole_tree() {
        let base = scratch("race");
        let dirs: Vec<_> = std::thread::scope(|s| {
            let h: Vec<_> = (0..8).map(|_| s.spawn(|| unpack_into(&base, false, TREE, "d2"))).collect();
            h.into_iter().map(|h| h.join().unwrap().unwrap()).collect()
        });
        assert!(dirs.iter().all(|d| *d == base.join("assets-d2") && holds(d, TREE)));
        assert_eq!(std::fs::read_dir(&base).unwrap().count(), 1);
        std::fs::remove_dir_all(&base).unwrap();
    }

    #[test]
    fn the_shared_tmp_fallback_is_made_private() {
        use std::os::unix::fs::PermissionsExt;
        let base = scratch("private");
        std::fs::create_dir(&base).unwrap();
        std::fs::set_permissions(&base, std::fs::Permissions::from_mode(0o777)).unwrap();
        unpack_into(&base, true, TREE, "d3").unwrap();
        assert_eq!(std::fs::metadata(&base).unwrap().permissions().mode() & 0o777, 0o700);
        std::fs::remove_dir_all(&base).unwrap();
    }

    #[test]
    fn an_unwritable_place_is_an_error_naming_it() {
        let e = unpack_into(Path::new("/proc/edan-no"), false, TREE, "d4").unwrap_err().to_string();
        assert!(e.contains("/proc/edan-no/assets-d4") && e.contains("XDG_CACHE_HOME"), "{e}");
    }

    #[test]
    fn files_take_precedence_and_bare_names_find_packaged_ones() {
        // This library embeds nothing: the source tree is the packaged tree here.
        let door = find(Kind::Scenario, Path::new("door")).unwrap();
        assert!(door.ends_with("scenarios/door.toml") && door.is_file(), "{}", door.display());
        assert_eq!(find(Kind::Scene, Path::new("open_floor.toml")).unwrap(), path("scenes/open_floor.toml").unwrap());
        let own = scratch("own");
        std::fs::create_dir_all(&own).unwrap();
        std::fs::write(own.join("door"), b"").unwrap();
        assert_eq!(find(Kind::Scenario, &own.join("door")).unwrap(), own.join("door"), "a file given by path is used");
        let e = find(Kind::Scenario, Path::new("dor")).unwrap_err().to_string();
        assert!(e.contains("dor") && e.contains("no packaged scenario") && e.contains("door, door_sequential"), "{e}");
        let e = find(Kind::Task, &own.join("nope.toml")).unwrap_err().to_string();
        assert!(e.contains("nope.toml: no such file"), "{e}");
        // A directory given where a file is asked for is named as such.
        std::fs::create_dir_all(own.join("runs")).unwrap();
        let e = find(Kind::Scenario, &own.join("runs")).unwrap_err().to_string();
        assert!(e.contains("runs: a directory, not a scenario file"), "{e}");
        assert!(names(Kind::Task).contains(&"door".to_string()));
        std::fs::remove_dir_all(&own).unwrap();
    }
}
