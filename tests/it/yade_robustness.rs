//! The YADE adapter against fake `yade` binaries (shell scripts; no YADE needed): every
//! failure is a clear `Error::Engine` carrying the tail of the peer's own output with the
//! banner filtered, never a panic or a hang, and no result directory is left behind.

use pilestress::engines::{yade, Engine, PeerOptions};
use pilestress::error::Error;
use pilestress::scene::Scene;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// A small pile (15 particles), leapfrog.
fn scene() -> Scene {
    Scene::from_toml_str(
        "[pile]\nslope = 60\nl0 = 5\nbase = \"bumpy\"\n[protocol]\nintegrator = \"leapfrog\"\n",
        "small.toml",
        &[],
    )
    .unwrap()
}

const BANNER: &str = "echo 'Welcome to Yade 2023.02a'
echo 'TCP python prompt on localhost:9000, auth cookie `abc`'
echo 'XMLRPC info provider on http://localhost:21000'
echo 'Running script driver.py'
";

/// Write an executable fake yade; it is called as `yade -n -x driver.py out` in the deck dir.
fn fake(dir: &Path, body: &str) -> PathBuf {
    let p = dir.join("yade");
    std::fs::write(&p, format!("#!/bin/sh\n{BANNER}{body}\n")).unwrap();
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
    p
}

fn run(bin: &Path, limit: Duration) -> Result<pilestress::io::ResultSet, Error> {
    let opts = PeerOptions {
        binary: Some(bin.to_path_buf()),
        time_limit: limit,
        ..PeerOptions::default()
    };
    yade::Yade.run(&scene(), &opts)
}

fn engine_error(r: Result<pilestress::io::ResultSet, Error>) -> (String, String) {
    match r {
        Err(Error::Engine {
            engine,
            message,
            log_tail,
        }) => {
            assert_eq!(engine, "yade");
            assert!(
                !log_tail.contains("TCP python prompt"),
                "banner not filtered: {log_tail}"
            );
            (message, log_tail)
        }
        Err(e) => panic!("expected an engine error, got {e}"),
        Ok(_) => panic!("expected an engine error, got a result"),
    }
}

/// Outputs a well-formed run would write: particles at rest where they started, no
/// contacts, three criteria. `particles` replaces the particle rows when given.
const GOOD_OUTPUTS: &str = r#"mkdir -p "$4"
awk -F, 'NR==1 {print "id,x,y,z,vx,vy,vz,mass,d"; next} {print $1","$6",0.0,"$7",0.0,0.0,0.0,"$9","$8}' initial.csv > "$4/particles.csv"
echo 'id1,id2,nx,ny,nz,pen,fx,fy,fz' > "$4/contacts.csv"
cat > "$4/status.json" <<'J'
{"scene": "small", "yade_version": "2023.02a", "steps": 11000, "converged": false,
 "criteria": [{"name": "ke_over_pe", "threshold": "1e-14", "value": "inf", "held": false, "held_since": null},
              {"name": "residual", "threshold": "1e-08", "value": "1.0", "held": false, "held_since": null},
              {"name": "stress_change", "threshold": "1e-09", "value": "inf", "held": false, "held_since": null}],
 "wall_seconds": "0.5", "notes": []}
J
"#;

#[test]
fn a_well_formed_fake_run_parses() {
    let dir = tempfile::tempdir().unwrap();
    let bin = fake(dir.path(), GOOD_OUTPUTS);
    let res = run(&bin, Duration::from_secs(30)).unwrap();
    assert_eq!(res.summary.engine, "yade");
    assert_eq!(res.summary.engine_version, "yade 2023.02a");
    assert_eq!(res.particles.len(), 15);
    assert_eq!(res.summary.steps, 11000);
    assert!(!res.summary.converged);
    assert!(res.summary.converged_by.starts_with("not converged"));
    assert!(res.summary.criteria[0].value.is_infinite());
}

#[test]
fn missing_binary_is_a_clear_error() {
    let (msg, _) = engine_error(run(
        Path::new("/nonexistent/bin/yade"),
        Duration::from_secs(5),
    ));
    assert!(
        msg.contains("/nonexistent/bin/yade (from --bin) does not exist"),
        "{msg}"
    );
}

#[test]
fn nonzero_exit_carries_the_log_tail() {
    let dir = tempfile::tempdir().unwrap();
    let bin = fake(
        dir.path(),
        "echo 'Traceback (most recent call last):' >&2\necho 'NameError: name LudingMat is not defined' >&2\nexit 1",
    );
    let (msg, tail) = engine_error(run(&bin, Duration::from_secs(30)));
    assert!(msg.contains("exited with status 1"), "{msg}");
    assert!(
        tail.contains("NameError: name LudingMat is not defined"),
        "{tail}"
    );
}

#[test]
fn a_blow_up_reported_by_the_script_is_shown() {
    let dir = tempfile::tempdir().unwrap();
    let bin = fake(
        dir.path(),
        "echo 'pilestress-yade: error: the simulation blew up at step 3000: particle 7 overlaps by 2.500e-1 d0 (limit 0.2 d0)' >&2\nexit 4",
    );
    let (msg, tail) = engine_error(run(&bin, Duration::from_secs(30)));
    assert!(msg.contains("status 4"), "{msg}");
    assert!(tail.contains("blew up at step 3000"), "{tail}");
}

#[test]
fn a_hang_is_killed_at_the_time_limit() {
    let dir = tempfile::tempdir().unwrap();
    // The child of the fake must die too (process group kill): `wait` would block on it.
    let bin = fake(dir.path(), "echo 'step 1000' \nsleep 300 &\nwait");
    let t0 = Instant::now();
    let (msg, tail) = engine_error(run(&bin, Duration::from_millis(1500)));
    let took = t0.elapsed();
    assert!(took < Duration::from_secs(20), "took {took:?}");
    assert!(
        msg.contains("did not finish within the time limit"),
        "{msg}"
    );
    assert!(tail.contains("step 1000"), "{tail}");
}

/// A run killed at its time limit never reaches the driver's cleanup at exit: pilestress
/// removes the folder YADE made for it (the driver names it in out/yade_tmp_dir at once).
#[test]
fn a_killed_run_leaves_no_yade_folder() {
    let dir = tempfile::tempdir().unwrap();
    let made = dir.path().join("made");
    let body = format!(
        "T=$(mktemp -d /tmp/yade-XXXXXX)\nmkdir -p \"$4\"\necho \"$T\" > \"$4/yade_tmp_dir\"\necho \"$T\" > {}\nsleep 300 &\nwait",
        made.display()
    );
    let bin = fake(dir.path(), &body);
    let (msg, _) = engine_error(run(&bin, Duration::from_millis(1500)));
    assert!(
        msg.contains("did not finish within the time limit"),
        "{msg}"
    );
    let t = std::fs::read_to_string(&made).unwrap();
    assert!(t.trim().starts_with("/tmp/yade-"), "{t}");
    assert!(
        !Path::new(t.trim()).exists(),
        "{} was left behind",
        t.trim()
    );
}

#[test]
fn exit_zero_without_outputs_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let bin = fake(dir.path(), "echo 'all done'");
    let (msg, tail) = engine_error(run(&bin, Duration::from_secs(30)));
    assert!(
        msg.contains("malformed output") && msg.contains("status.json"),
        "{msg}"
    );
    assert!(tail.contains("all done"));
}

#[test]
fn truncated_particles_csv_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let body = format!("{GOOD_OUTPUTS}\nhead -c 300 \"$4/particles.csv\" > \"$4/p\" && mv \"$4/p\" \"$4/particles.csv\"");
    let bin = fake(dir.path(), &body);
    let (msg, _) = engine_error(run(&bin, Duration::from_secs(30)));
    assert!(msg.contains("particles.csv"), "{msg}");
}

#[test]
fn nan_in_outputs_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let body =
        format!("{GOOD_OUTPUTS}\nsed -i '5s/^\\([0-9]*\\),[^,]*,/\\1,nan,/' \"$4/particles.csv\"");
    let bin = fake(dir.path(), &body);
    let (msg, _) = engine_error(run(&bin, Duration::from_secs(30)));
    assert!(
        msg.contains("particles.csv: line 5") && msg.contains("not finite"),
        "{msg}"
    );
}

#[test]
fn a_contact_with_an_unknown_particle_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let body =
        format!("{GOOD_OUTPUTS}\necho '3,99,1.0,0.0,0.0,1e-6,0.0,0.0,0.0' >> \"$4/contacts.csv\"");
    let bin = fake(dir.path(), &body);
    let (msg, _) = engine_error(run(&bin, Duration::from_secs(30)));
    assert!(
        msg.contains("contacts.csv: line 2") && msg.contains("does not exist"),
        "{msg}"
    );
}

#[test]
fn malformed_status_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let body = format!("{GOOD_OUTPUTS}\necho '{{\"steps\": ' > \"$4/status.json\"");
    let bin = fake(dir.path(), &body);
    let (msg, _) = engine_error(run(&bin, Duration::from_secs(30)));
    assert!(msg.contains("status.json"), "{msg}");
}

#[test]
fn failed_peer_leaves_no_result_directory() {
    let dir = tempfile::tempdir().unwrap();
    let bin = fake(dir.path(), "exit 2");
    let scene_file = dir.path().join("small.toml");
    std::fs::write(
        &scene_file,
        "[pile]\nslope = 60\nl0 = 5\nbase = \"bumpy\"\n",
    )
    .unwrap();
    let out = dir.path().join("result");
    let args = pilestress::cli::PeerArgs {
        set: vec!["protocol.integrator=leapfrog".into()],
        binary: Some(bin),
        timeout: 30,
        mpi: None,
        keep: None,
        force: false,
    };
    let r = pilestress::cli::run_peer("yade", &scene_file, &out, &args);
    assert!(matches!(r, Err(Error::Engine { .. })));
    assert!(!out.exists());
}

#[test]
fn unsupported_scenes_fail_before_running() {
    let dir = tempfile::tempdir().unwrap();
    // Would hang if it ran.
    let bin = fake(dir.path(), "sleep 300");
    let opts = PeerOptions {
        binary: Some(bin),
        time_limit: Duration::from_secs(600),
        ..PeerOptions::default()
    };
    let verlet = Scene::from_toml_str(
        "[pile]\nslope = 60\nl0 = 5\nbase = \"bumpy\"\n",
        "v.toml",
        &[],
    )
    .unwrap();
    match yade::Yade.run(&verlet, &opts) {
        Err(Error::SceneKey { key, message, .. }) => {
            assert_eq!(key, "protocol.integrator");
            assert!(
                message.contains("--set protocol.integrator=leapfrog"),
                "{message}"
            );
        }
        _ => panic!("a verlet scene must be refused"),
    }
    let clip = Scene::from_toml_str(
        "[pile]\nslope = 60\nl0 = 5\nbase = \"bumpy\"\n[material]\nclip_attractive = true\n[protocol]\nintegrator = \"leapfrog\"\n",
        "c.toml",
        &[],
    )
    .unwrap();
    match yade::Yade.run(&clip, &opts) {
        Err(Error::SceneKey { key, .. }) => assert_eq!(key, "material.clip_attractive"),
        _ => panic!("clip_attractive must be refused"),
    }
    let d = tempfile::tempdir().unwrap();
    assert!(yade::Yade.export(&clip, d.path()).is_err());
}

#[test]
fn version_of_a_fake() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("yade");
    std::fs::write(&p, "#!/bin/sh\necho 'Yade version: 2023.02a '\n").unwrap();
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
    assert_eq!(
        yade::Yade.version(Some(&p)).as_deref(),
        Some("yade 2023.02a")
    );
    assert_eq!(
        yade::Yade.version(Some(Path::new("/nonexistent/yade"))),
        None
    );
}

#[test]
fn cli_without_yade_on_path_says_how_to_get_it() {
    let dir = tempfile::tempdir().unwrap();
    let scene_file = dir.path().join("small.toml");
    std::fs::write(
        &scene_file,
        "[pile]\nslope = 60\nl0 = 5\nbase = \"bumpy\"\n",
    )
    .unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_pilestress"))
        .args(["peer", "yade"])
        .arg(&scene_file)
        .args(["--set", "protocol.integrator=leapfrog", "--out"])
        .arg(dir.path().join("res"))
        .env_clear()
        .env("PATH", "/nonexistent")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("YADE binary was not found") && err.contains("PILESTRESS_YADE"),
        "{err}"
    );
    assert!(!dir.path().join("res").exists());
}

#[test]
fn cli_export_writes_the_deck() {
    let dir = tempfile::tempdir().unwrap();
    let scene_file = dir.path().join("small.toml");
    std::fs::write(&scene_file, "[pile]\nslope = 60\nl0 = 5\nbase = \"flat\"\n").unwrap();
    let deck = dir.path().join("deck");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_pilestress"))
        .args(["export", "yade"])
        .arg(&scene_file)
        .arg("--out")
        .arg(&deck)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let py = std::fs::read_to_string(deck.join("params.py")).unwrap();
    assert!(
        py.contains("FLOOR_Z = 0.0"),
        "flat base: the floor is in the deck"
    );
    assert!(
        py.contains("YADE integrates with leapfrog"),
        "a verlet scene says what runs"
    );
    let csv = std::fs::read_to_string(deck.join("initial.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 15);
    // Self-contained: the one driver comes along.
    let driver = std::fs::read_to_string(deck.join("driver.py")).unwrap();
    assert_eq!(driver, pilestress::engines::yade::DRIVER);
}
