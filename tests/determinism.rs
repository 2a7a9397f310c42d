//! The same scene and seed give bit-identical output files.

mod common;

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
