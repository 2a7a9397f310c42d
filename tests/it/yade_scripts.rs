//! The committed YADE decks are current and have no copies: `yade_scripts/driver.py` is
//! the one driver (the binary embeds it), and `yade_scripts/<scene name>/` holds only what
//! is the scene's (`params.py`, `initial.csv`, `scene.toml`), byte for byte what
//! `pilestress export yade` writes. The by-hand command of yade_scripts/README.md runs and
//! gives the very run `pilestress peer yade` makes. To regenerate after a deliberate change:
//! `PILESTRESS_BLESS=1 cargo test --release --test it yade_scripts::`.

use crate::common;

use pilestress::engines::yade::{self, Yade, DRIVER_FILE};
use pilestress::engines::{Engine, PeerOptions};
use pilestress::scene::Scene;
use std::path::Path;
use std::process::Command;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");
/// The files of a scene's folder (the driver is shared).
const SCENE_FILES: [&str; 3] = ["params.py", "initial.csv", "scene.toml"];

/// Every scene's deck, exported into `dir/<scene name>/`; returns the scene names.
fn export_all(dir: &Path) -> Vec<String> {
    // Relative, as the decks record their scene's path (cargo runs tests in the package root).
    let (names, skipped) =
        pilestress::cli::export_all(&Yade, Path::new("reference/scenes"), dir, &[], false).unwrap();
    for (name, why) in &skipped {
        println!("no deck for {name}: {why}");
    }
    assert!(names.len() + skipped.len() >= 20, "{} scenes", names.len());
    names
}

#[test]
fn yade_scripts_are_current_and_hold_one_driver() {
    let committed = Path::new(ROOT).join("yade_scripts");
    let tmp = tempfile::tempdir().unwrap();
    let names = export_all(tmp.path());
    let bless = std::env::var_os("PILESTRESS_BLESS").is_some();
    let fresh_driver = std::fs::read(tmp.path().join(&names[0]).join(DRIVER_FILE)).unwrap();
    assert_eq!(fresh_driver, yade::DRIVER.as_bytes());
    assert_eq!(
        std::fs::read(committed.join(DRIVER_FILE)).unwrap(),
        fresh_driver,
        "the binary embeds yade_scripts/driver.py"
    );
    for name in &names {
        let (fresh, old) = (tmp.path().join(name), committed.join(name));
        if bless {
            std::fs::create_dir_all(&old).unwrap();
        }
        for f in SCENE_FILES {
            let text = std::fs::read(fresh.join(f)).unwrap();
            if bless {
                std::fs::write(old.join(f), &text).unwrap();
            }
            assert!(
                text == std::fs::read(old.join(f)).unwrap_or_default(),
                "yade_scripts/{name}/{f} is out of date: run PILESTRESS_BLESS=1 cargo test --release --test it yade_scripts::"
            );
        }
        // No copy of the driver, and nothing else, beside a scene's parameters.
        let mut held: Vec<String> = std::fs::read_dir(&old)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        held.sort();
        let mut want: Vec<String> = SCENE_FILES.iter().map(|s| s.to_string()).collect();
        want.sort();
        assert_eq!(held, want, "yade_scripts/{name}/ holds other files");
    }
}

/// The by-hand command the README shows, with OUTDIR and the scene filled in.
fn readme_command() -> Vec<String> {
    let readme = std::fs::read_to_string(Path::new(ROOT).join("yade_scripts/README.md")).unwrap();
    let line = readme
        .lines()
        .map(str::trim)
        .find(|l| l.starts_with("yade -n -x yade_scripts/driver.py"))
        .expect("README.md shows `yade -n -x yade_scripts/driver.py OUTDIR yade_scripts/<scene>`");
    line.split_whitespace().map(String::from).collect()
}

#[test]
fn the_readme_command_runs_a_scene_as_peer_yade_does() {
    let cmd = readme_command();
    assert_eq!(cmd[4..], ["OUTDIR", "yade_scripts/<scene>"], "{cmd:?}");
    let Some(bin) = common::family::peer_binary("yade", "YADE", yade::ENV_VAR, "yade") else {
        return;
    };
    // A 6-particle pile: the deck folder holds the scene's files only, as in yade_scripts/.
    let sc = Scene::from_toml_str(
        "[pile]\nslope = 60\nl0 = 3\nbase = \"bumpy\"\n[protocol]\nintegrator = \"leapfrog\"\nramp_steps = 1500\nmax_steps = 10000\n",
        "tiny.toml",
        &[],
    )
    .unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let deck = tmp.path().join("tiny");
    std::fs::create_dir(&deck).unwrap();
    Yade.export(&sc, &deck).unwrap();
    std::fs::remove_file(deck.join(DRIVER_FILE)).unwrap();
    let by_hand = tmp.path().join("by_hand");
    let st = Command::new(&bin)
        .args(&cmd[1..4])
        .arg(&by_hand)
        .arg(&deck)
        .current_dir(ROOT)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    // The same scene through the adapter, its work folder kept: the same bytes.
    let keep = tmp.path().join("keep");
    let opts = PeerOptions {
        binary: Some(bin),
        work_dir: Some(keep.clone()),
        ..PeerOptions::default()
    };
    Yade.run(&sc, &opts).unwrap();
    for f in ["particles.csv", "contacts.csv", "body_stress.csv"] {
        assert_eq!(
            std::fs::read(by_hand.join(f)).unwrap(),
            std::fs::read(keep.join("out").join(f)).unwrap(),
            "{f} differs between the README command and `peer yade`"
        );
    }
}
