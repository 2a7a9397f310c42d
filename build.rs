//! Generates the list of reference files embedded in the binary (`src/reference.rs`), so
//! that an installed pilestress finds its reference scenes and pinned peer results from any
//! directory. One `include_str!` per file of `reference/`, sorted by path.

use std::path::{Path, PathBuf};

fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            walk(&p, out);
        } else {
            out.push(p);
        }
    }
}

fn main() {
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("set by cargo"));
    let reference = root.join("reference");
    // A directory is scanned for any change below it.
    println!("cargo:rerun-if-changed=reference");
    let mut files = Vec::new();
    walk(&reference, &mut files);
    files.sort();
    let mut src = String::from("&[\n");
    for f in &files {
        let rel = f.strip_prefix(&reference).expect("under reference/");
        let rel = rel.to_string_lossy().replace('\\', "/");
        src.push_str(&format!(
            "    ({rel:?}, include_str!({:?})),\n",
            f.display().to_string()
        ));
    }
    src.push_str("]\n");
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("set by cargo"));
    std::fs::write(out.join("reference_files.rs"), src).expect("OUT_DIR is writable");
}
