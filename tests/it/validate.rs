//! The main job: `pilestress validate --quick` passes on this machine, says which peers it
//! skipped, and writes a self-contained report that renders in a browser.

use crate::common;

use std::path::Path;
use std::process::Command;

use crate::common::required;

fn chromium() -> Option<std::path::PathBuf> {
    ["/usr/bin/chromium", "/usr/bin/chromium-browser"]
        .iter()
        .map(Path::new)
        .find(|p| p.exists())
        .map(|p| p.to_path_buf())
}

#[test]
fn validate_quick_passes_and_writes_a_rendering_report() {
    let tmp = tempfile::tempdir().unwrap();
    let report = tmp.path().join("report");
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let o = Command::new(common::bin())
        .current_dir(root)
        .args(["validate", "--quick", "--report", report.to_str().unwrap()])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(
        o.status.code(),
        Some(0),
        "validate failed:\n{stdout}\n{stderr}"
    );
    assert!(stdout.contains("PASSED"), "{stdout}");
    // Every engine is either run (its version is reported) or said to be skipped.
    for e in ["lammps", "liggghts", "yade"] {
        assert!(
            stdout.contains(&format!("engine {e}:")) || stdout.contains(&format!("skipped {e}:")),
            "{e} neither run nor skipped:\n{stdout}"
        );
    }
    let html = std::fs::read_to_string(report.join("report.html")).unwrap();
    let md = std::fs::read_to_string(report.join("report.md")).unwrap();
    assert!(
        md.contains("## Summary matrix") && md.contains("## Environment"),
        "{md}"
    );
    assert!(
        html.matches("<svg").count() >= 8 * 4,
        "too few charts in the report"
    );
    // Self-contained: nothing is loaded from elsewhere (the SVG namespace URI is not a load).
    assert!(
        !html.contains("src=\"") && !html.contains("<link") && !html.contains("@import"),
        "the report must not load anything"
    );
    // The buckled pile's static states (the pinned results) are compared on invariants
    // only, and the report says why.
    assert!(
        md.contains("fig1a_bumpy60_L1_20") && md.contains("invariants only"),
        "{md}"
    );
    // Every live peer is compared per particle at the fixed step after the ramp with the
    // native run of its integrator, on each of the eight frictionless linear quick scenes
    // (the buckled pile too: there the state at a fixed step is a function of the
    // protocol), LAMMPS also on the Hertz pile, and the report names the protocol of every
    // comparison.
    let fixed = format!(
        "fixed step {} (ramp + {})",
        10_000 + pilestress::report::validate::FIXED_STEPS_AFTER_RAMP,
        pilestress::report::validate::FIXED_STEPS_AFTER_RAMP
    );
    for (e, native) in [
        ("lammps", "native (verlet, step 11000)"),
        ("liggghts", "native (verlet, step 11000)"),
        ("yade", "native (leapfrog, step 11000)"),
    ] {
        if !stdout.contains(&format!("engine {e}:")) {
            continue;
        }
        let agree = format!("{native} vs {e}: AGREE [{fixed}]");
        assert_eq!(
            stdout.matches(&agree).count(),
            if e == "lammps" { 9 } else { 8 },
            "{e}: not compared per particle at the fixed step on every scene:\n{stdout}"
        );
        assert!(
            md.contains(&format!("{native} vs {e} ({fixed}): agree (")),
            "{md}"
        );
    }
    assert!(md.contains("(static state): invariants only"), "{md}");
    issue16_scenes(&stdout, &md);

    match chromium() {
        None => {
            assert!(
                !required("chromium"),
                "chromium is required (PILESTRESS_REQUIRE_PEERS) but not installed"
            );
            println!("chromium not installed: the rendering check did not run");
        }
        Some(bin) => {
            let png = tmp.path().join("report.png");
            let profile = tmp.path().join("chromium-profile");
            let url = format!("file://{}", report.join("report.html").display());
            let common_args = [
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-quic",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
            ];
            let dom = Command::new(&bin)
                .args(common_args)
                .arg(format!("--user-data-dir={}", profile.display()))
                .args(["--dump-dom", &url])
                .output()
                .unwrap();
            let dom_text = String::from_utf8_lossy(&dom.stdout);
            assert!(
                dom.status.success(),
                "chromium failed: {}",
                String::from_utf8_lossy(&dom.stderr)
            );
            // The rendered DOM holds the charts (SVG parsed into elements with polylines).
            assert!(
                dom_text.matches("<svg").count() >= 8 * 4,
                "charts missing in the rendered DOM"
            );
            assert!(
                dom_text.contains("<polyline") || dom_text.contains("<path"),
                "no chart lines rendered"
            );
            let shot = Command::new(&bin)
                .args(common_args)
                .arg(format!("--user-data-dir={}", profile.display()))
                .args([
                    &format!("--screenshot={}", png.display()),
                    "--window-size=1200,2400",
                    &url,
                ])
                .output()
                .unwrap();
            assert!(
                shot.status.success(),
                "chromium screenshot failed: {}",
                String::from_utf8_lossy(&shot.stderr)
            );
            let bytes = std::fs::read(&png).unwrap();
            assert!(
                bytes.starts_with(b"\x89PNG") && bytes.len() > 20_000,
                "screenshot is empty ({} bytes)",
                bytes.len()
            );
            if let Ok(keep) = std::env::var("PILESTRESS_KEEP_SCREENSHOT") {
                let _ = std::fs::copy(&png, keep);
            }
        }
    }
}

/// An installed pilestress works from any directory: run where there is no `reference/`,
/// validate reads the pinned peer results embedded in the binary (and says so), and finds
/// the scene given on disk. One small scene with three pinned peers keeps it short.
#[test]
fn validate_outside_the_repository_uses_the_embedded_reference() {
    let tmp = tempfile::tempdir().unwrap();
    let name = "fnet_bumpy30_L1_19_c_p1_15";
    let scenes = tmp.path().join("scenes");
    std::fs::create_dir(&scenes).unwrap();
    let text = pilestress::reference::scene_text(name).expect("the scene is embedded");
    std::fs::write(scenes.join(format!("{name}.toml")), text).unwrap();
    let o = Command::new(common::bin())
        .current_dir(tmp.path())
        .args(["validate", "--engines", "none", "--scenes", "scenes"])
        .args(["--report", "report"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{stdout}\n{stderr}");
    assert!(
        stderr.contains("pinned results reference (embedded in pilestress"),
        "{stderr}"
    );
    assert!(stderr.contains("scenes scenes (on disk)"), "{stderr}");
    for peer in ["lammps", "liggghts", "yade"] {
        assert!(
            stdout.contains(&format!("{peer} (pinned): AGREE")),
            "{peer}: {stdout}"
        );
    }
}

/// The report does not depend on how many runs go at a time: one at a time and four at a
/// time give the same validation.json up to the wall times and the date. Two small scenes
/// without live peers (native, its leapfrog and the well-posedness reruns, seven runs).
#[test]
fn validate_report_is_the_same_for_any_number_of_jobs() {
    let tmp = tempfile::tempdir().unwrap();
    let scenes = tmp.path().join("scenes");
    std::fs::create_dir(&scenes).unwrap();
    for name in ["fnet_bumpy30_L1_19_c_p1_15", "fnet_bumpy30_L1_19_c_m1_150"] {
        let text = pilestress::reference::scene_text(name).expect("the scene is embedded");
        std::fs::write(scenes.join(format!("{name}.toml")), text).unwrap();
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let json = |jobs: &str| {
        let report = tmp.path().join(format!("report-{jobs}"));
        let o = Command::new(common::bin())
            .current_dir(root)
            .args(["validate", "--engines", "none", "--jobs", jobs, "--scenes"])
            .arg(&scenes)
            .arg("--report")
            .arg(&report)
            .output()
            .unwrap();
        assert_eq!(
            o.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
        let mut v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(report.join("validation.json")).unwrap())
                .unwrap();
        v["date"] = serde_json::Value::Null;
        for c in v["accuracy"].as_array_mut().unwrap() {
            c["wall_seconds"] = serde_json::Value::Null;
        }
        for s in v["scenes"].as_array_mut().unwrap() {
            for r in s["runs"].as_array_mut().unwrap() {
                r["wall_seconds"] = serde_json::Value::Null;
            }
        }
        v
    };
    let one = json("1");
    assert_eq!(one["scenes"].as_array().unwrap().len(), 2);
    assert!(one["scenes"][0]["pairs"].as_array().unwrap().len() >= 2);
    assert_eq!(one, json("4"));
}

/// The embedded copy is the reference folder as it is: same files, same text.
#[test]
fn the_embedded_reference_is_the_reference_folder() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("reference");
    let mut on_disk = Vec::new();
    let mut stack = vec![root.clone()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let key = p
                    .strip_prefix(&root)
                    .unwrap()
                    .to_string_lossy()
                    .into_owned();
                on_disk.push((key, std::fs::read_to_string(&p).unwrap()));
            }
        }
    }
    on_disk.sort();
    let embedded: Vec<(String, String)> = pilestress::reference::FILES
        .iter()
        .map(|(k, t)| (k.to_string(), t.to_string()))
        .collect();
    assert_eq!(embedded.len(), on_disk.len());
    assert!(
        embedded == on_disk,
        "an embedded file differs from reference/"
    );
}

/// The fixed-step tolerance set fails what it must: two native runs of the buckled pile to
/// step 11 000 agree exactly, a 1e-12 m jitter of the start moves the state at that step
/// beyond its per-particle limits (positions 1e-10 d0; the jitter, 6.7e-10 d0, has grown to
/// 3.2e-8 d0 there on the buckling pile), and
/// runs stopped at different steps are not compared as one state.
#[test]
fn fixed_step_comparison_fails_a_different_start_or_step() {
    let tmp = tempfile::tempdir().unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let scene = root.join("reference/scenes/fig1a_bumpy60_L1_20.toml");
    let run = |name: &str, sets: &[&str]| {
        let out = tmp.path().join(name);
        let mut c = Command::new(common::bin());
        c.arg("run").arg(&scene).arg("--out").arg(&out);
        for s in ["static.residual=1e-300"].iter().chain(sets) {
            c.args(["--set", s]);
        }
        let o = c.output().unwrap();
        // Exit 2: not static, as a run stopped at its step limit is.
        assert_eq!(
            o.status.code(),
            Some(2),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
        out
    };
    let a = run("a", &["protocol.max_steps=11000"]);
    let a2 = run("a2", &["protocol.max_steps=11000"]);
    let jit = run(
        "jit",
        &[
            "protocol.max_steps=11000",
            "protocol.jitter=1e-12",
            "protocol.seed=1",
        ],
    );
    let later = run("later", &["protocol.max_steps=12000"]);
    let compare = |b: &Path| {
        let o = Command::new(common::bin())
            .arg("compare")
            .arg(&a)
            .arg(b)
            .args(["--tolerance", "fixed-step"])
            .output()
            .unwrap();
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stdout).into_owned(),
        )
    };
    let (code, text) = compare(&a2);
    assert_eq!(code, Some(0), "{text}");
    assert!(
        text.contains("Verdict: AGREE — every check of tolerance set \"fixed-step\""),
        "{text}"
    );
    let (code, text) = compare(&jit);
    assert_eq!(code, Some(2), "{text}");
    assert!(text.contains("position per particle"), "{text}");
    let failed = text
        .lines()
        .find(|l| l.starts_with("Verdict"))
        .unwrap_or_default();
    assert!(failed.contains("position per particle"), "{text}");
    let (code, text) = compare(&later);
    assert_eq!(code, Some(2), "{text}");
    let failed = text
        .lines()
        .find(|l| l.starts_with("Verdict"))
        .unwrap_or_default();
    assert!(failed.contains("same step"), "{text}");
}

/// The line of validate's stdout summary for `scene`.
fn scene_line<'a>(stdout: &'a str, scene: &str) -> &'a str {
    stdout
        .lines()
        .find(|l| l.starts_with(scene) && l.contains(" vs "))
        .unwrap_or_else(|| panic!("no summary line for {scene}:\n{stdout}"))
}

/// Issue 16 in the quick set: the Hertz pile and the frictional pile on every engine.
/// LAMMPS runs the same model: per particle at the fixed step (the frictional pile at
/// 5000 + 1000) and against its pinned static state. LIGGGHTS and YADE differ in named ways:
/// on the Hertz pile the dashpot only, so their static states are compared as usual; on the
/// frictional pile the tangential model, reported as MODEL DIFFERENCE within the measured
/// band, the differences named in the report. The frictional pile is not well-posed per
/// particle (the jitter test), and the report says so with the number.
fn issue16_scenes(stdout: &str, md: &str) {
    let hertz = scene_line(stdout, "hertz_bumpy60_L1_8_smallg");
    let fric = scene_line(stdout, "fric_bumpy30_L1_19_mu_0_5");
    assert!(
        fric.contains("native vs lammps (pinned): AGREE [static state]")
            && fric.contains("native vs liggghts (pinned): MODEL DIFFERENCE [static state]")
            && fric.contains("native (leapfrog) vs yade (pinned): MODEL DIFFERENCE [static state]")
            && hertz.contains("native vs lammps (pinned): AGREE [static state]")
            && hertz.contains("native vs liggghts (pinned): AGREE [static state]")
            && hertz.contains("native (leapfrog) vs yade (pinned): AGREE [static state]"),
        "{hertz}\n{fric}"
    );
    let live = |e: &str| stdout.contains(&format!("engine {e}:"));
    let step = "[fixed step 6000 (ramp + 1000)]";
    if live("lammps") {
        assert!(
            fric.contains(&format!(
                "native (verlet, step 6000) vs lammps: AGREE {step}"
            )),
            "{fric}"
        );
    }
    if live("liggghts") {
        assert!(
            fric.contains(&format!(
                "native (verlet, step 6000) vs liggghts: MODEL DIFFERENCE {step}"
            )) && hertz.contains("native vs liggghts: AGREE [static state]"),
            "{hertz}\n{fric}"
        );
    }
    if live("yade") {
        assert!(
            fric.contains(&format!(
                "native (leapfrog, step 6000) vs yade: MODEL DIFFERENCE {step}"
            )) && hertz.contains("native (leapfrog) vs yade: AGREE [static state]"),
            "{hertz}\n{fric}"
        );
    }
    assert!(
        md.contains("## Model differences")
            && md.contains("liggghts: tangential history update — ")
            && md.contains("yade: no tangential dashpot — ")
            && md.contains("liggghts: Hertz dashpot — "),
        "{md}"
    );
    assert!(
        md.contains("| fric_bumpy30_L1_19_mu_0_5 | 92 | no |")
            && md.contains("A frictional static state depends on the path")
            && md.contains("of the largest stress) at particle"),
        "{md}"
    );
}
