//! Coarse-grained fields (`pilestress fields`, `src/observe/fields.rs`): the identities the
//! Goldhirsch/Weinhart contact stress satisfies, checked on a native run of the small-g 60°
//! pile and on LAMMPS's pinned result of the same scene.

use crate::common;

use pilestress::io::ResultSet;
use pilestress::observe::fields::{
    self, CoarseGrainer, FieldMap, FieldOptions, Grid, Kernel, Smoothing,
};
use std::path::PathBuf;
use std::sync::OnceLock;

const SCENE: &str = "bumpy60_L1_20_smallg";

fn native() -> &'static ResultSet {
    static R: OnceLock<ResultSet> = OnceLock::new();
    R.get_or_init(|| common::run(SCENE, &[]))
}

fn pinned_lammps() -> ResultSet {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("reference/lammps")
        .join(SCENE);
    ResultSet::read(&dir).expect("pinned LAMMPS result")
}

/// ε = max over offsets a of |H² Σ_k ψ(r_k − a) − 1|: how far the grid sum of one
/// normalised kernel is from 1 (sampled over a 16 × 16 set of sub-cell offsets).
fn grid_quadrature_error(kernel: Kernel, w: f64, h: f64) -> f64 {
    let sm = Smoothing::new(kernel, w);
    let n = (sm.cutoff / h).ceil() as i64 + 2;
    let mut worst = 0.0f64;
    for a in 0..16 {
        for b in 0..16 {
            let (ax, az) = (h * a as f64 / 16.0, h * b as f64 / 16.0);
            let mut s = 0.0;
            for i in -n..=n {
                for j in -n..=n {
                    let (x, z) = (i as f64 * h - ax, j as f64 * h - az);
                    s += sm.psi2(x * x + z * z);
                }
            }
            worst = worst.max((s * h * h - 1.0).abs());
        }
    }
    worst
}

/// Largest component of |Σ σ(r) H² − Σ σ_i V_i| relative to the largest component of
/// Σ σ_i V_i, and the bound ε Σ_c |sym(f ⊗ l)| / max |Σ σ_i V_i|.
fn integral_error(r: &ResultSet, map: &FieldMap, eps: f64) -> (f64, f64) {
    let grid = map.integral();
    let part = fields::particle_integral(r);
    let scale = part.iter().map(|v| v.abs()).fold(0.0, f64::max);
    let err = (0..3)
        .map(|k| (grid[k] - part[k]).abs())
        .fold(0.0, f64::max)
        / scale;
    // Each component of the grid integral is Σ_c t_c (1 + e_c) with |e_c| ≤ ε.
    let mut abs = [0.0f64; 3];
    for c in &r.contacts {
        let (lx, lz) = fields::branch(r, c);
        abs[0] += (c.fx * lx).abs();
        abs[1] += (c.fz * lz).abs();
        abs[2] += (0.5 * (c.fx * lz + c.fz * lx)).abs();
    }
    let bound = eps * abs.iter().cloned().fold(0.0, f64::max) / scale;
    (err, bound)
}

/// (a) ∫ σ dA = Σ_i σ_i V_i: the grid sum of the field against the particles' sum.
///
/// The identity is exact for the continuous field (each branch carries a normalised kernel
/// along its length); on the grid each branch's weight is a grid sum of ψ, which differs
/// from 1 by at most ε = max_a |H² Σ_k ψ(r_k − a) − 1|, measured here (Lucy W = 1,
/// H = 0.25: ε = 6.3e-4; Gauss: 1.8e-3). So the relative error is at most ε Σ_c |f ⊗ l| / |Σ σ_i V_i|,
/// which is ε for a pile whose contacts are all compressive (xx and zz). Asserted: at most
/// that bound and at most 1e-3 at the default spacing (measured: 7e-9 Lucy, 2e-7 Gauss:
/// the grid errors of the many branches, at incommensurate offsets, nearly cancel).
#[test]
fn integral_of_the_field_is_the_sum_of_particle_stresses() {
    let r = native();
    let o = FieldOptions::default();
    let map = fields::compute(r, &o).unwrap();
    let eps = grid_quadrature_error(o.kernel, o.width, o.spacing);
    let (err, bound) = integral_error(r, &map, eps);
    println!(
        "integral identity (Lucy, W = 1, H = 0.25, {} x {} grid): relative error {err:.2e}, grid quadrature epsilon {eps:.2e}, bound {bound:.2e}",
        map.grid.nx, map.grid.nz
    );
    assert!(
        err <= bound * (1.0 + 1e-9) + 1e-12,
        "{err:e} > bound {bound:e}"
    );
    assert!(err <= 1e-3, "{err:e}");
    let og = FieldOptions {
        kernel: Kernel::Gauss,
        ..o
    };
    let mg = fields::compute(r, &og).unwrap();
    let epsg = grid_quadrature_error(og.kernel, og.width, og.spacing);
    let (eg, bg) = integral_error(r, &mg, epsg);
    println!("integral identity (Gauss, W = 1, H = 0.25): relative error {eg:.2e}, epsilon {epsg:.2e}, bound {bg:.2e}");
    assert!(eg <= bg * (1.0 + 1e-9) + 1e-12, "{eg:e} > bound {bg:e}");
    assert!(eg <= 1e-3, "{eg:e}");
}

/// Bulk particles: six neighbours within 1.01 d0 and none of them fixed.
fn bulk_particles(r: &ResultSet) -> Vec<usize> {
    let d0 = r.summary.d0;
    let ps = &r.particles;
    (0..ps.len())
        .filter(|&i| {
            !ps[i].fixed
                && ps
                    .iter()
                    .filter(|q| {
                        q.id != i && !q.fixed && {
                            let (dx, dz) = (q.x - ps[i].x, q.z - ps[i].z);
                            (dx * dx + dz * dz).sqrt() < 1.01 * d0
                        }
                    })
                    .count()
                    == 6
        })
        .collect()
}

/// Residual of ∂_x σ_xz + ∂_z σ_zz + ρ g at the bulk grid points, by central differences
/// of step `step` grid spacings, second order (`fourth` false) or the fourth-order stencil
/// (Richardson's combination of steps `step` and 2 `step`). Returns max |residual| / max ρ g,
/// max |residual| / max |∂_z σ_zz| and the number of points.
fn divergence_residual(
    r: &ResultSet,
    map: &FieldMap,
    step: usize,
    fourth: bool,
) -> (f64, f64, usize) {
    let d0 = r.summary.d0;
    let g = r.summary.g;
    let grid = &map.grid;
    let h = grid.h;
    let ps = &r.particles;
    // A grid point is in the bulk when every particle within c + d0 of it is a bulk
    // particle (six mobile neighbours): the kernel there sees no fixed particle, no wall
    // contact and no particle of the free surface.
    let bulk: std::collections::BTreeSet<usize> = bulk_particles(r).into_iter().collect();
    let reach = map.cutoff + d0;
    let m = 2 * step;
    let (mut worst, mut scale, mut term, mut count) = (0.0f64, 0.0f64, 0.0f64, 0usize);
    let d = |f: &dyn Fn(isize) -> f64, k: usize| -> f64 {
        let k = k as isize;
        let hk = k as f64 * h;
        let c2 = (f(k) - f(-k)) / (2.0 * hk);
        if fourth {
            let c4 = (f(2 * k) - f(-2 * k)) / (4.0 * hk);
            (4.0 * c2 - c4) / 3.0
        } else {
            c2
        }
    };
    for j in m..grid.nz - m {
        for i in m..grid.nx - m {
            let (x, z) = (grid.x(i), grid.z(j));
            let near: Vec<usize> = ps
                .iter()
                .filter(|p| ((p.x - x).powi(2) + (p.z - z).powi(2)).sqrt() < reach)
                .map(|p| p.id)
                .collect();
            if near.is_empty() || !near.iter().all(|k| bulk.contains(k)) {
                continue;
            }
            let dxz = d(&|o| map.get((i as isize + o) as usize, j).s[2], step);
            let dzz = d(&|o| map.get(i, (j as isize + o) as usize).s[1], step);
            let rg = map.get(i, j).rho * g;
            worst = worst.max((dxz + dzz + rg).abs());
            scale = scale.max(rg);
            term = term.max(dzz.abs());
            count += 1;
        }
    }
    (worst / scale, worst / term, count)
}

/// The momentum-balance residuals of a result: second-order central differences at
/// H = W/4, W/8, W/16 (Lucy, W = 1), and the fourth-order stencil at H = W/16; each as
/// max |residual| / max ρ g over the bulk points.
fn balance(r: &ResultSet) -> ([f64; 3], f64) {
    let mut second = [0.0; 3];
    let mut fourth = 0.0;
    for (k, spacing) in [0.25, 0.125, 0.0625].into_iter().enumerate() {
        let o = FieldOptions {
            spacing,
            ..FieldOptions::default()
        };
        let map = fields::compute(r, &o).unwrap();
        let (res, rel, n) = divergence_residual(r, &map, 1, false);
        assert!(n > 500, "only {n} bulk points");
        println!(
            "  div sigma + rho g, Lucy W = 1, H = {spacing}, 2nd-order central differences: max |residual| = {res:.2e} max rho g = {rel:.2e} max |d szz/dz| ({n} bulk points)"
        );
        second[k] = res;
        if k == 2 {
            let (res4, rel4, _) = divergence_residual(r, &map, 1, true);
            println!(
                "  div sigma + rho g, Lucy W = 1, H = {spacing}, 4th-order central differences: {res4:.2e} max rho g = {rel4:.2e} max |d szz/dz|"
            );
            fourth = res4;
        }
    }
    (second, fourth)
}

/// (b) Momentum balance of the fields in the bulk of the static pile:
/// ∂_x σ_xz + ∂_z σ_zz + ρ g = 0 (compression positive, z up).
///
/// For the coarse-grained fields this holds exactly wherever the kernel sees only
/// force-balanced particles (Goldhirsch 2010): the residual force of the static state
/// (< 1e-9 m g per particle) is all that is left. What remains is the central difference:
/// its error is (H²/6) ∂³σ. Each term of the divergence is much larger than ρ g (σ varies
/// by the load of a whole column on the kernel's length W), so at the default H = W/4 the
/// second-order residual is of the order of ρ g itself (measured 0.55 ρ g, 0.24 of
/// max |∂_z σ_zz|); it falls as H² (measured ×3.5 and ×3.7 per halving) and the fourth-order
/// stencil at H = W/16 leaves 4e-3 ρ g. Asserted: a factor of at least 3 per halving of H
/// (O(H²): the residual is discretisation, not physics) and a fourth-order residual below
/// 1e-2 ρ g at H = W/16.
#[test]
fn divergence_of_stress_balances_gravity_in_the_bulk() {
    println!("native {SCENE}:");
    let (second, fourth) = balance(native());
    assert!(
        second[0] / second[1] > 3.0 && second[1] / second[2] > 3.0,
        "{second:?}"
    );
    assert!(fourth < 1e-2, "{fourth:e}");
}

/// ∫ over the disc of particle p of σ(r) dA, by polar quadrature (composite Gauss–Legendre
/// in the radius with panels of W/4, trapezoidal in the angle with W/16 at the rim).
fn disc_integral(cg: &CoarseGrainer, x: f64, z: f64, radius: f64, w: f64) -> [f64; 3] {
    let gl = [
        (-0.861_136_311_594_052_6, 0.347_854_845_137_453_9),
        (-0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
        (0.339_981_043_584_856_3, 0.652_145_154_862_546_1),
        (0.861_136_311_594_052_6, 0.347_854_845_137_453_9),
    ];
    let panels = ((radius / (w / 4.0)).ceil() as usize).max(4);
    let nt = ((2.0 * std::f64::consts::PI * radius / (w / 16.0)).ceil() as usize).max(64);
    let mut s = [0.0; 3];
    let dr = radius / panels as f64;
    let dt = 2.0 * std::f64::consts::PI / nt as f64;
    for k in 0..panels {
        for (xi, wi) in gl {
            let rho = dr * (k as f64 + 0.5 + 0.5 * xi);
            for t in 0..nt {
                let th = dt * t as f64;
                let v = cg.at(x + rho * th.cos(), z + rho * th.sin());
                for (a, b) in s.iter_mut().zip(&v.s) {
                    *a += b * rho * 0.5 * dr * wi * dt;
                }
            }
        }
    }
    s
}

/// (c) As W shrinks, ∫_disc σ dA / V_i tends to σ_i for a bulk particle. (σ_i is defined
/// per cell area V_i = (√3/2) d², which the disc, of area π d²/4, does not fill: the plain
/// disc average tends to σ_i V_i / (π d²/4) = 1.10 σ_i.) In the limit the kernel sits on
/// the branches, half of each of the particle's branches lies in its disc (the contact
/// point is at r − δ/2 from the centre), and ∫_disc σ = −Σ_c q_c ⊗ f_c = σ_i V_i. For
/// W ≥ 0.37 d0 the kernels of the neighbours' own branches reach into the disc; below, only
/// the curvature of the rim at the contact points is left, O(W²).
#[test]
fn disc_average_tends_to_particle_stress_as_width_shrinks() {
    let r = native();
    let bulk = bulk_particles(r);
    // The bulk particle nearest the middle of the bulk.
    let (mx, mz) = bulk.iter().fold((0.0, 0.0), |a, &i| {
        (a.0 + r.particles[i].x, a.1 + r.particles[i].z)
    });
    let (mx, mz) = (mx / bulk.len() as f64, mz / bulk.len() as f64);
    let &pid = bulk
        .iter()
        .min_by(|&&a, &&b| {
            let da = (r.particles[a].x - mx).powi(2) + (r.particles[a].z - mz).powi(2);
            let db = (r.particles[b].x - mx).powi(2) + (r.particles[b].z - mz).powi(2);
            da.total_cmp(&db)
        })
        .unwrap();
    let p = &r.particles[pid];
    let st = &r.stress[pid];
    let target = [st.sxx, st.szz, st.sxz];
    let scale = target.iter().map(|v| v.abs()).fold(0.0, f64::max);
    let v = pilestress::observe::cell_area(p.d);
    let d0 = r.summary.d0;
    let mut errs = Vec::new();
    for w in [1.0, 0.5, 0.25, 0.125, 0.0625] {
        let cg = CoarseGrainer::new(r, Kernel::Lucy, w * d0);
        let s = disc_integral(&cg, p.x, p.z, 0.5 * p.d, w * d0);
        let err = (0..3)
            .map(|k| (s[k] / v - target[k]).abs())
            .fold(0.0, f64::max)
            / scale;
        println!(
            "particle {pid} (row {}, index {}): W = {w}: max |<sigma>_disc V_disc/V_i - sigma_i| / |sigma_i| = {err:.2e}",
            p.row, p.index
        );
        errs.push(err);
    }
    for k in 1..errs.len() {
        assert!(errs[k] < errs[k - 1], "not decreasing: {errs:?}");
    }
    assert!(*errs.last().unwrap() < 1e-2, "{errs:?}");
}

/// (d) The fields of a peer's result: LAMMPS's pinned run of the same scene satisfies the
/// integral identity to the same bound, and its field agrees with the native one.
#[test]
fn fields_of_a_pinned_lammps_result() {
    let l = pinned_lammps();
    let o = FieldOptions::default();
    let map = fields::compute(&l, &o).unwrap();
    let eps = grid_quadrature_error(o.kernel, o.width, o.spacing);
    let (err, bound) = integral_error(&l, &map, eps);
    println!("LAMMPS pinned {SCENE}:");
    let (second, fourth) = balance(&l);
    let (diff, _) = fields::difference(native(), &l, &o).unwrap();
    println!(
        "LAMMPS pinned {SCENE}: integral identity error {err:.2e} (bound {bound:.2e}); max |dsigma| native vs LAMMPS / max |sigma| = {diff:.2e}"
    );
    assert!(
        err <= bound * (1.0 + 1e-9) + 1e-12 && err <= 1e-3,
        "{err:e}"
    );
    assert!(
        second[0] / second[1] > 3.0 && second[1] / second[2] > 3.0,
        "{second:?}"
    );
    assert!(fourth < 1e-2, "{fourth:e}");
    assert!(diff < 1e-6, "{diff:e}");
    // The same grid for both: the grid lines sit on multiples of H.
    let g = Grid::covering(&[native(), &l], o.spacing * l.summary.d0, map.cutoff);
    assert_eq!((g.nx, g.nz), (map.grid.nx, map.grid.nz));
}

/// `compare` reports the field-level difference in its text and JSON, in both modes.
#[test]
fn compare_reports_the_field_difference_in_every_mode() {
    use pilestress::compare::{self, tolerance, Mode};
    let l = pinned_lammps();
    for mode in [
        Mode::Full,
        Mode::InvariantsOnly {
            reason: "test".into(),
        },
    ] {
        let c = compare::compare(native(), &l, &tolerance::identical_protocol(), mode).unwrap();
        let f = c.fields.as_ref().expect("field difference");
        println!(
            "compare native vs LAMMPS pinned: field max|dsigma| / max|sigma| = {:.2e} ({} x {} grid)",
            f.max_rel, f.nx, f.nz
        );
        assert!(f.max_rel < 1e-6, "{f:?}");
        let text = compare::report::render(&c);
        assert!(text.contains("Coarse-grained stress fields"), "{text}");
        let json = serde_json::to_value(&c).unwrap();
        assert!(json["fields"]["max_rel"].as_f64().unwrap() < 1e-6);
    }
}

/// `pilestress fields` under the output contract: writes fields.csv and the two SVGs with a
/// marker, replaces its own output, refuses a foreign directory and an --out inside the
/// result directory; fields.csv has empty principal cells where σ = 0 and never NaN.
#[test]
fn fields_command_writes_under_the_output_contract() {
    let t = tempfile::tempdir().unwrap();
    let res = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("reference/lammps")
        .join(SCENE);
    let out = t.path().join("f");
    let run = |args: &[&str]| {
        std::process::Command::new(common::bin())
            .arg("fields")
            .arg(&res)
            .args(args)
            .output()
            .unwrap()
    };
    for _ in 0..2 {
        let o = run(&["--out", out.to_str().unwrap()]);
        assert_eq!(
            o.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let marker = std::fs::read_to_string(out.join(".pilestress")).unwrap();
    assert!(marker.starts_with("pilestress output: fields"), "{marker}");
    let csv = std::fs::read_to_string(out.join("fields.csv")).unwrap();
    assert!(csv.starts_with("x,z,rho,sxx,szz,sxz,smax,smin,phi\n"));
    assert!(!csv.to_lowercase().contains("nan"));
    assert!(csv.lines().any(|l| l.ends_with(",,,")));
    for f in ["sigma_zz.svg", "v_row.svg"] {
        let svg = std::fs::read_to_string(out.join(f)).unwrap();
        assert!(svg.contains("<svg") && !svg.contains("NaN"), "{f}");
    }
    // Gauss kernel and other W, H are accepted; nonsense is a usage error (exit 1).
    let o = run(&[
        "--out",
        out.to_str().unwrap(),
        "--kernel",
        "gauss",
        "--width",
        "0.5",
    ]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let o = run(&["--out", out.to_str().unwrap(), "--spacing", "0"]);
    assert_eq!(o.status.code(), Some(1));
    // A foreign directory is refused and left as it was.
    let mine = t.path().join("mine");
    std::fs::create_dir(&mine).unwrap();
    std::fs::write(mine.join("notes.txt"), "mine").unwrap();
    let o = run(&["--out", mine.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(std::fs::read_dir(&mine).unwrap().count(), 1);
    // Never into the result directory itself.
    let o = run(&["--out", res.join("fields").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(!res.join("fields").exists());
}
