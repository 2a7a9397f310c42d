//! The committed YADE decks in `yade_scripts/<scene name>/` are current: regenerating them
//! from `reference/scenes/` gives the same bytes. To regenerate after a deliberate change:
//! `PILESTRESS_BLESS=1 cargo test --test yade_scripts`.

use pilestress::engines::yade::Yade;
use std::path::Path;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

#[test]
fn yade_scripts_are_current() {
    let root = Path::new(ROOT);
    // Relative, as the decks record their scene's path (cargo runs tests in the package root).
    let scenes = Path::new("reference/scenes");
    let committed = root.join("yade_scripts");
    if std::env::var_os("PILESTRESS_BLESS").is_some() {
        pilestress::cli::export_all(&Yade, scenes, &committed, &[], false).unwrap();
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let (names, skipped) =
        pilestress::cli::export_all(&Yade, scenes, tmp.path(), &[], false).unwrap();
    for (name, why) in &skipped {
        println!("no deck for {name}: {why}");
    }
    let dirs: Vec<_> = names.iter().map(|n| tmp.path().join(n)).collect();
    assert!(dirs.len() + skipped.len() >= 20, "{} scenes", dirs.len());
    for d in dirs {
        let name = d.file_name().unwrap();
        for f in ["pile.py", "initial.csv", "scene.toml"] {
            let fresh = std::fs::read(d.join(f)).unwrap();
            let old = std::fs::read(committed.join(name).join(f)).unwrap_or_default();
            assert!(
                fresh == old,
                "yade_scripts/{}/{f} is out of date: run PILESTRESS_BLESS=1 cargo test --test yade_scripts",
                name.to_string_lossy()
            );
        }
    }
}
