//! Embeds every file under the repository's `assets/` (sorted, by relative path) as
//! `FILES`, with a digest of names and contents as `DIGEST` (the unpacked copy's directory
//! name). Cargo reruns this when anything under `assets/` changes.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<_> =
        std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())).map(|e| e.unwrap().path()).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            walk(&p, out);
        } else {
            out.push(p);
        }
    }
}

fn main() {
    let root =
        Path::new(&std::env::var("CARGO_MANIFEST_DIR").unwrap()).join("../../assets").canonicalize().expect("assets/ beside crates/");
    println!("cargo:rerun-if-changed={}", root.display());
    let mut files = Vec::new();
    walk(&root, &mut files);
    // FNV-1a 64 over (name, 0, length, contents): a cache key, not a security measure (the
    // unpacked copy is compared byte for byte before use).
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |b: &[u8]| {
        for &x in b {
            h ^= u64::from(x);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    };
    let mut src =
        String::from("/// Every packaged file: (path relative to `assets/`, contents).\npub static FILES: &[(&str, &[u8])] = &[\n");
    for f in &files {
        let rel = f.strip_prefix(&root).unwrap().to_str().expect("asset paths are UTF-8").replace('\\', "/");
        let bytes = std::fs::read(f).unwrap();
        eat(rel.as_bytes());
        eat(&[0]);
        eat(&(bytes.len() as u64).to_le_bytes());
        eat(&bytes);
        writeln!(src, "    ({rel:?}, include_bytes!({:?})),", f.display().to_string()).unwrap();
    }
    src.push_str("];\n");
    writeln!(src, "/// Digest of the names and contents of [`FILES`].\npub const DIGEST: &str = \"{h:016x}\";").unwrap();
    std::fs::write(Path::new(&std::env::var("OUT_DIR").unwrap()).join("files.rs"), src).unwrap();
}
