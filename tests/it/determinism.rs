//! The same scene and seed give bit-identical output files.

use crate::common;

use std::process::Command;

fn strip_wall_time(json: &str) -> String {
    json.lines()
        .filter(|l| !l.contains("\"wall_seconds\""))
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn two_runs_are_bit_identical() {
    let tmp = tempfile::tempdir().unwrap();
    for (scene, extra) in [
        ("fnet_bumpy30_L1_19_c_m1_750", "protocol.integrator=gear5"),
        ("fig2b_flat30_L0_22", "protocol.jitter=1e-12"),
    ] {
        let mut outs = Vec::new();
        for k in 0..2 {
            let out = tmp.path().join(format!("{scene}-{k}"));
            let st = Command::new(common::bin())
                .args([
                    "run",
                    common::scene_path(scene).to_str().unwrap(),
                    "--out",
                    out.to_str().unwrap(),
                    "--set",
                    extra,
                ])
                .output()
                .unwrap();
            assert!(
                st.status.success(),
                "{}",
                String::from_utf8_lossy(&st.stderr)
            );
            outs.push(out);
        }
        for f in ["particles.csv", "contacts.csv", "stress.csv", "scene.toml"] {
            let a = std::fs::read(outs[0].join(f)).unwrap();
            let b = std::fs::read(outs[1].join(f)).unwrap();
            assert!(a == b, "{scene}: {f} differs between two runs");
        }
        let a = std::fs::read_to_string(outs[0].join("summary.json")).unwrap();
        let b = std::fs::read_to_string(outs[1].join("summary.json")).unwrap();
        assert_eq!(
            strip_wall_time(&a),
            strip_wall_time(&b),
            "{scene}: summary differs"
        );
    }
}

/// The pair kernel runs on AVX2 where the CPU has it and on plain scalar code otherwise; both
/// must do the same IEEE operations in the same order, so the output must be the same bits
/// (not merely close). The scenes cover the unclipped and the clipped law, a bumpy and a
/// flat base (wall force), and polydisperse growth (pair reach refreshed every step).
#[test]
fn every_instruction_set_gives_the_same_bits() {
    let tmp = tempfile::tempdir().unwrap();
    let isas: Vec<&str> = pilestress::force::Isa::available()
        .iter()
        .map(|i| i.name())
        .collect();
    if isas.len() < 2 {
        eprintln!("note: this CPU runs only {isas:?}; nothing to compare across");
    }
    for (scene, extra) in [
        ("fig1b_bumpy30_L1_20", vec![]),
        ("fig2a_flat60_L0_20", vec!["material.clip_attractive=true"]),
        (
            "fdis_bumpy30_L1_97_r_1_30",
            vec!["pile.l0=23", "pile.polydispersity.ramp_steps=3000"],
        ),
    ] {
        let mut outs = Vec::new();
        for isa in &isas {
            let out = tmp.path().join(format!("{scene}-{isa}"));
            let mut args = vec![
                "run".to_string(),
                common::scene_path(scene).display().to_string(),
                "--out".into(),
                out.display().to_string(),
                "--isa".into(),
                isa.to_string(),
            ];
            for e in &extra {
                args.extend(["--set".to_string(), e.to_string()]);
            }
            let st = Command::new(common::bin()).args(&args).output().unwrap();
            assert!(
                st.status.success(),
                "{scene} --isa {isa}: {}",
                String::from_utf8_lossy(&st.stderr)
            );
            outs.push(out);
        }
        for (isa, out) in isas.iter().zip(&outs).skip(1) {
            for f in ["particles.csv", "contacts.csv", "stress.csv"] {
                let a = std::fs::read(outs[0].join(f)).unwrap();
                let b = std::fs::read(out.join(f)).unwrap();
                assert!(a == b, "{scene}: {f} differs between {} and {isa}", isas[0]);
            }
        }
    }
}

/// `--threads 2` splits the fused Verlet step between two threads by particle halves; each
/// pair and each particle is still computed by one thread with the same operations, so the
/// bits must not change, nor against `--isa scalar` on two threads (scalar pass 1 and drift).
/// The 1717-particle pile lists about 5100 pairs, above the 1024 from which the step uses the
/// second thread (its wall time changes with `--threads`, so the split path runs), over
/// 60 000 steps that rebuild the list many times (a new split at each); the clipped law and
/// the flat base's wall force are covered by the second scene; the 30° L1 = 20 pile (~600
/// pairs) stays serial, and its bits must not depend on the flag either.
#[test]
fn two_threads_give_the_same_bits() {
    let tmp = tempfile::tempdir().unwrap();
    for (scene, extra) in [
        ("fig1b_bumpy30_L1_97", vec!["protocol.max_steps=60000"]),
        (
            "fig2b_flat30_L0_100",
            vec![
                "protocol.method=md",
                "material.clip_attractive=true",
                "protocol.max_steps=30000",
            ],
        ),
        ("fig1b_bumpy30_L1_20", vec![]),
    ] {
        let mut outs = Vec::new();
        let variants: [&[&str]; 3] = [
            &["--threads", "1"],
            &["--threads", "2"],
            &["--threads", "2", "--isa", "scalar"],
        ];
        for (v, flags) in variants.iter().enumerate() {
            let out = tmp.path().join(format!("{scene}-{v}"));
            let mut args = vec![
                "run".to_string(),
                common::scene_path(scene).display().to_string(),
                "--out".into(),
                out.display().to_string(),
            ];
            args.extend(flags.iter().map(|f| f.to_string()));
            for e in &extra {
                args.extend(["--set".to_string(), e.to_string()]);
            }
            let st = Command::new(common::bin()).args(&args).output().unwrap();
            // A run cut short by max_steps exits 2 and still writes its result.
            assert!(
                matches!(st.status.code(), Some(0) | Some(2)),
                "{scene} {flags:?}: {}",
                String::from_utf8_lossy(&st.stderr)
            );
            // The terminal says which way the steps ran: the first batch of a big pile
            // always runs on two threads (then the faster way), a small pile on one.
            let said = String::from_utf8_lossy(&st.stdout);
            let line = said
                .lines()
                .find(|l| l.trim_start().starts_with("threads:"));
            let want = match (v, scene) {
                (0, _) => None,
                (_, "fig1b_bumpy30_L1_20") => Some("threads: one (two asked for"),
                _ => Some("threads: two on "),
            };
            assert_eq!(
                line.map(|l| want.is_some_and(|w| l.trim_start().starts_with(w))),
                want.map(|_| true),
                "{scene} {flags:?}: {said}"
            );
            outs.push(out);
        }
        for f in ["particles.csv", "contacts.csv", "stress.csv"] {
            let a = std::fs::read(outs[0].join(f)).unwrap();
            for (out, flags) in outs.iter().zip(&variants).skip(1) {
                let b = std::fs::read(out.join(f)).unwrap();
                assert!(
                    a == b,
                    "{scene}: {f} differs between --threads 1 and {flags:?}"
                );
            }
        }
    }
}

#[test]
fn an_instruction_set_the_cpu_lacks_is_refused_by_name() {
    let tmp = tempfile::tempdir().unwrap();
    let st = Command::new(common::bin())
        .args([
            "run",
            common::scene_path("fig1b_bumpy30_L1_20").to_str().unwrap(),
            "--out",
            tmp.path().join("o").to_str().unwrap(),
            "--isa",
            "sse9",
        ])
        .output()
        .unwrap();
    assert_eq!(
        st.status.code(),
        Some(1),
        "usage errors exit 1 (2 means disagree)"
    );
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(
        err.contains("--isa") && err.contains("scalar, avx2 or avx512"),
        "{err}"
    );
    assert!(!tmp.path().join("o").exists());
}

/// A batch of steps (`Pile::advance_steps`, passes B and A fused across steps) must leave the
/// bits of as many single steps (`Pile::advance`, each with its own pass A and plain pass B),
/// on one thread and on two, whatever the batch lengths. A skin of 0.002 d0 rebuilds the list
/// within the first few hundred steps of the 1717-particle pile (asserted: the rebuild path of
/// a batch, which stores the threads' pages back before the build, is what must run), and
/// gravity changes at every step of the ramp, so each step's g must go to that step.
#[test]
fn batches_of_steps_give_the_bits_of_single_steps() {
    use pilestress::scene::{build, Scene};
    use pilestress::solver::Pile;
    let path = common::scene_path("fig1b_bumpy30_L1_97");
    let over = ["neighbor.skin=0.002".to_string()];
    let scene = Scene::load(&path, &over).expect("scene");
    let make = |threads: usize| {
        let state = build::initial_state(&scene).expect("state");
        let mut p = Pile::new(&scene, state, false).expect("pile");
        p.field.pairs.set_threads(threads);
        p
    };
    let steps = 1500u64;
    let g = |s: u64| 9.81 * s as f64 / 10_000.0;
    let mut single = make(1);
    for s in 1..=steps {
        single.advance(g(s));
    }
    let builds = single.field.neighbors.builds;
    assert!(
        builds >= 3,
        "only {builds} list builds: the test misses rebuilds"
    );
    for threads in [1, 2] {
        let mut batched = make(threads);
        let mut s = 0;
        for len in [1u64, 7, 500, 2, 990] {
            let gs: Vec<f64> = (s + 1..=s + len).map(g).collect();
            batched.advance_steps(&gs);
            s += len;
        }
        assert_eq!((s, batched.step), (steps, steps));
        assert_eq!(batched.field.neighbors.builds, builds, "{threads} threads");
        let (a, b) = (&single.p, &batched.p);
        for (name, x, y) in [
            ("x", &a.x, &b.x),
            ("z", &a.z, &b.z),
            ("vx", &a.vx, &b.vx),
            ("vz", &a.vz, &b.vz),
            ("fx", &a.fx, &b.fx),
            ("fz", &a.fz, &b.fz),
        ] {
            let bits = |v: &Vec<f64>| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
            assert!(bits(x) == bits(y), "{name} differs on {threads} threads");
        }
    }
}

/// The two threads split the particles where their measured times say (`balance`), so the
/// split differs from run to run: the bits must not. The 1717-particle pile's ramp on two
/// threads with the split held at a quarter, half and three quarters of the modelled work
/// (cuts far from the balanced one: one thread does three times the other's work), and
/// with the split the times choose, and switching between one thread and two every batch
/// (as `pace` may), against one thread, in batches of 500 steps (the balance moves between
/// batches), with a skin that rebuilds the list.
#[test]
fn the_split_between_two_threads_does_not_change_the_bits() {
    use pilestress::scene::{build, Scene};
    use pilestress::solver::Pile;
    let path = common::scene_path("fig1b_bumpy30_L1_97");
    let over = ["neighbor.skin=0.002".to_string()];
    let scene = Scene::load(&path, &over).expect("scene");
    // share: held (Some), timed (None), or NaN: the way flips between one thread and two
    // every batch.
    let run = |threads: usize, share: Option<f64>| {
        let state = build::initial_state(&scene).expect("state");
        let mut p = Pile::new(&scene, state, false).expect("pile");
        p.field.pairs.set_threads(threads);
        match share {
            Some(s) if s.is_nan() => p.field.pairs.flip_threads(),
            Some(s) => p.field.pairs.hold_share(s),
            None => {}
        }
        for b in 0..6u64 {
            let gs: Vec<f64> = (b * 500 + 1..=(b + 1) * 500)
                .map(|s| 9.81 * s as f64 / 10_000.0)
                .collect();
            p.advance_steps(&gs);
        }
        assert!(p.field.neighbors.builds >= 3, "the test misses rebuilds");
        if share.is_some_and(f64::is_nan) {
            assert_eq!(p.field.pairs.steps_by_threads(), [1500, 1500]);
        } else if share.is_some() {
            assert_eq!(p.field.pairs.steps_by_threads(), [0, 3000]);
        }
        let bits = |v: &Vec<f64>| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
        let state = [&p.p.x, &p.p.z, &p.p.vx, &p.p.vz, &p.p.fx, &p.p.fz].map(bits);
        (state, p.field.pairs.split_at())
    };
    let (one, none) = run(1, None);
    assert_eq!(none, None, "one thread has no split");
    // The held shares cut the pile in three different places, all inside it.
    let cuts: Vec<usize> = [0.25, 0.5, 0.75]
        .iter()
        .map(|&s| run(2, Some(s)).1.expect("a split on two threads"))
        .collect();
    assert!(cuts[0] < cuts[1] && cuts[1] < cuts[2], "cuts {cuts:?}");
    for share in [Some(0.25), Some(0.5), Some(0.75), None, Some(f64::NAN)] {
        assert!(
            run(2, share).0 == one,
            "two threads at share {share:?} differ from one"
        );
    }
}
