//! `pilestress bench --quick` writes its tables and charts, and the measured stability
//! limits agree with theory.

mod common;

use std::process::Command;

#[test]
fn quick_bench_measures_stability_limits_as_theory_says() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("bench");
    let o = Command::new(common::bin())
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "bench",
            "--quick",
            "--out",
            out.to_str().unwrap(),
            "--engines",
            "none",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in [
        "stability.csv",
        "accuracy_collision.csv",
        "observed_order.csv",
        "accuracy_pile.csv",
        "scaling.csv",
        "stability.svg",
        "accuracy_collision_eps_vs_evals.svg",
        "bench.json",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let rows: Vec<std::collections::HashMap<String, String>> =
        csv::Reader::from_path(out.join("stability.csv"))
            .unwrap()
            .deserialize()
            .map(|r| r.unwrap())
            .collect();
    let get = |name: &str, col: &str| -> f64 {
        rows.iter().find(|r| r["integrator"] == name).unwrap()[col]
            .parse()
            .unwrap()
    };
    // Velocity Verlet and leapfrog are stable for ω0·dt < 2 on the undamped oscillator.
    // Verlet's bisection lands within 1e-6 of 2. Leapfrog at exactly 2 grows only linearly
    // (a double eigenvalue −1), so a 20 000-step run declares it unstable a little below:
    // 1 % covers that; a wrong scheme (e.g. symplectic Euler with the force at the wrong
    // time, limit √2... or explicit Euler, unstable at any dt) is far outside.
    for name in ["verlet", "leapfrog"] {
        let w = get(name, "undamped");
        assert!((w - 2.0).abs() / 2.0 < 0.01, "{name}: undamped limit {w}");
        assert!((get(name, "undamped_theory") - 2.0).abs() < 1e-12);
        // Damping lowers the limit, and run enforces the damped one.
        assert!(
            get(name, "damped") < w && (get(name, "enforced") - get(name, "damped")).abs() < 1e-9
        );
        // The pile survives at least up to the enforced limit (the limit is conservative).
        assert!(
            get(name, "pile") >= 0.98 * get(name, "enforced"),
            "{name}: pile limit below the enforced one"
        );
    }
    // Gear5 (six values) is much less stable than Verlet.
    let gear = get("gear5", "undamped");
    assert!(gear > 0.3 && gear < 1.0, "gear5 limit {gear}");
    let orders: Vec<std::collections::HashMap<String, String>> =
        csv::Reader::from_path(out.join("observed_order.csv"))
            .unwrap()
            .deserialize()
            .map(|r| r.unwrap())
            .collect();
    // The force jumps at contact onset: every scheme is (about) first order in y_max.
    for r in orders.iter().filter(|r| r["measure"] == "y_max") {
        let p: f64 = r["observed_order"].parse().unwrap();
        assert!(
            (0.7..1.5).contains(&p),
            "{}: observed order {p}",
            r["integrator"]
        );
    }
    // Native runs once per instruction set of its pair kernel; the results are bit-identical,
    // so every row stops at the same step, and each has a real (positive, finite) cost.
    let peers: Vec<std::collections::HashMap<String, String>> =
        csv::Reader::from_path(out.join("peers.csv"))
            .unwrap()
            .deserialize()
            .map(|r| r.unwrap())
            .collect();
    let isas = pilestress::force::Isa::available();
    let native: Vec<_> = peers
        .iter()
        .filter(|r| r["engine"].starts_with("native ("))
        .collect();
    assert_eq!(
        native.len(),
        isas.len(),
        "one native row per instruction set"
    );
    for r in &native {
        assert_eq!(r["steps"], native[0]["steps"], "{}", r["engine"]);
        for k in ["ns_per_atom_step", "ns_per_atom_step_cpu"] {
            let v: f64 = r[k].parse().unwrap();
            assert!(v.is_finite() && v > 0.0, "{} {k} = {v}", r["engine"]);
        }
    }
    assert!(
        native[0]["engine"].contains(pilestress::force::Isa::detect().name()),
        "the default instruction set comes first"
    );
}
