//! The Hertz normal law f = KN √(R_eff δ) δ − mu v_n (`material.law = "hertz"`): two-body
//! collisions against the closed form and against LAMMPS, and a Hertz pile against LAMMPS.
//!
//! Closed form (undamped, f = K δ^(3/2), K = KN √R_eff, reduced mass m): energy gives the
//! largest overlap δ_m = (5 m v²/(4K))^(2/5), and the contact lasts
//! t_c = 2 (δ_m/v) ∫₀¹ dx/√(1 − x^(5/2)) = 2 (δ_m/v) (2/5) B(2/5, 1/2)
//!     = 3.2180654597 (m/K)^(2/5) v^(−1/5)
//! (Johnson, Contact Mechanics, 1985, §11.4; the constant is 2 · 1.4716 · (5/4)^(2/5),
//! with B(2/5, 1/2) = Γ(2/5) Γ(1/2)/Γ(9/10)). The quadrature below checks the constant.

use crate::common::family::{self, Case};
use pilestress::engines::lammps::{self, Lammps};
use pilestress::engines::liggghts;
use pilestress::engines::{yade, Engine, PeerOptions};
use pilestress::force::{ForceField, PileField};
use pilestress::integrate;
use pilestress::io::ResultSet;
use pilestress::model::law::Hertz;
use pilestress::model::{ContactLaw, Particles, Walls};
use pilestress::scene::IntegratorKind;
use pilestress::solver::{self, RunOptions};
use std::path::Path;
use std::process::Command;

const D: f64 = 1.5e-3;
const M: f64 = 1e-5;
/// The matched KN of the reference Hertz pile (reference/scenes/hertz_bumpy60_L1_20_smallg).
const KN: f64 = 2.882e7;
/// The scene's dashpot mu = gamma m0 (1.67e3 1/s × 1e-5 kg).
const MU: f64 = 1.67e-2;
const C_TC: f64 = 3.2180654597190435;

fn law(mu: f64) -> ContactLaw {
    // The scales (r_bound, delta_ref, delta_max) are not used by the force.
    let h = Hertz {
        kn: KN,
        mu,
        r_bound: 0.5 * D,
        delta_ref: 1e-8,
        delta_max: 1e-6,
    };
    ContactLaw::hertz(h, false)
}

/// The partner of the moving particle.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Partner {
    Mobile,
    Immobile,
    Wall,
}

impl Partner {
    /// (reduced mass, effective radius).
    fn reduced(self) -> (f64, f64) {
        match self {
            Partner::Mobile => (0.5 * M, 0.25 * D),
            Partner::Immobile => (M, 0.25 * D),
            Partner::Wall => (M, 0.5 * D),
        }
    }
}

fn closed_tc(partner: Partner, v: f64) -> f64 {
    let (m, r) = partner.reduced();
    C_TC * (m / (KN * r.sqrt())).powf(0.4) * v.powf(-0.2)
}

/// The gap at the start: 0.37 of a step's travel, so that contact begins between steps.
fn gap(v: f64, dt: f64) -> f64 {
    0.37 * v * dt
}

/// Native velocity-Verlet trajectory: the overlap and the relative speed after each step.
fn native(partner: Partner, v: f64, dt: f64, mu: f64, steps: usize) -> Vec<(f64, f64)> {
    let g = gap(v, dt);
    let (n, first, x, z, vx, vz) = match partner {
        Partner::Wall => (1, 0, vec![0.0], vec![0.5 * D + g], vec![0.0], vec![-v]),
        _ => {
            let first = usize::from(partner == Partner::Immobile);
            (
                2,
                first,
                vec![0.0, D + g],
                vec![0.0; 2],
                vec![0.0, -v],
                vec![0.0; 2],
            )
        }
    };
    let inv: Vec<f64> = (0..n)
        .map(|i| if i < first { 0.0 } else { 1.0 / M })
        .collect();
    let mut p = Particles {
        x,
        z,
        vx,
        vz,
        fx: vec![0.0; n],
        fz: vec![0.0; n],
        radius: vec![0.5 * D; n],
        mass: vec![M; n],
        inv_mx: inv.clone(),
        inv_mz: inv,
        first_mobile: first,
    };
    let walls = Walls {
        bottom: (partner == Partner::Wall).then_some(0.0),
        ..Walls::default()
    };
    let mut field = PileField::new(law(mu), walls, 0.2 * D);
    field.compute_forces(&mut p);
    let mut integ = integrate::make(IntegratorKind::Verlet, n);
    integ.init(&p, dt);
    let mut out = Vec::with_capacity(steps);
    for _ in 0..steps {
        integ.step(&mut p, &mut field, dt);
        out.push(match partner {
            Partner::Wall => (0.5 * D - p.z[0], p.vz[0]),
            _ => (D - (p.x[1] - p.x[0]), p.vx[1] - p.vx[0]),
        });
    }
    out
}

/// Contact time (onset and end interpolated linearly between steps) and coefficient of
/// restitution (relative speed after separation over the impact speed).
fn collision(traj: &[(f64, f64)], v: f64, dt: f64) -> (f64, f64) {
    let (mut t_in, mut t_out, mut after) = (None, None, None);
    let mut prev = traj[0].0;
    for (k, &(ov, _)) in traj.iter().enumerate().skip(1) {
        let t = (k + 1) as f64 * dt;
        if t_in.is_none() && ov > 0.0 {
            t_in = Some(t - dt * ov / (ov - prev));
        } else if t_in.is_some() && ov <= 0.0 {
            t_out = Some(t - dt * ov / (ov - prev));
            after = traj.get(k + 1).map(|s| s.1);
            break;
        }
        prev = ov;
    }
    let tc = t_out.expect("contact ended") - t_in.expect("contact began");
    (tc, after.expect("a step after separation") / v)
}

#[test]
fn closed_form_constant_is_the_integral() {
    // ∫₀¹ dx/√(1 − x^(5/2)) with x = 1 − s² (removes the endpoint singularity), midpoint rule.
    let n = 200_000;
    let h = 1.0 / n as f64;
    let mut i = 0.0;
    for k in 0..n {
        let s = (k as f64 + 0.5) * h;
        let x: f64 = 1.0 - s * s;
        i += 2.0 * s / (1.0 - x.powf(2.5)).sqrt() * h;
    }
    let c = 2.0 * i * 1.25f64.powf(0.4);
    assert!((c - C_TC).abs() < 1e-6, "constant {c} vs {C_TC}");
}

/// Undamped, dt = t_c/4000: the Hertz force rises from zero as δ^(3/2), so the O(dt) onset
/// error of the linear law (tests/it/collision.rs) is absent. Measured: t_c within 3.2e-8
/// relative of the closed form, e = 1 − 4e-10, slope −0.2000000; allowed 1e-6, 1e-8 and
/// 1e-6 (30x or more). A wrong R_eff (the wall's r against r/2) moves t_c by 15 %, a wrong
/// reduced mass by 32 %, a linear law's v-independent t_c gives slope 0.
#[test]
fn undamped_collision_matches_the_closed_form_and_scales_as_v_to_minus_one_fifth() {
    for partner in [Partner::Mobile, Partner::Immobile, Partner::Wall] {
        let mut logs = Vec::new();
        for v in [0.01, 0.1] {
            let tc0 = closed_tc(partner, v);
            let dt = tc0 / 4000.0;
            let traj = native(partner, v, dt, 0.0, 5000);
            let (tc, e) = collision(&traj, v, dt);
            println!(
                "{partner:?} v = {v}: t_c = {tc:.10e} s (closed form {tc0:.10e}), e = {e:.10}"
            );
            assert!(
                (tc - tc0).abs() < 1e-6 * tc0,
                "{partner:?} v = {v}: t_c {tc:e} vs {tc0:e}"
            );
            assert!((e - 1.0).abs() < 1e-8, "{partner:?} v = {v}: e = {e}");
            logs.push((v.ln(), tc.ln()));
        }
        // Over a decade of v, against −1/5.
        let slope = (logs[1].1 - logs[0].1) / (logs[1].0 - logs[0].0);
        println!("{partner:?}: d ln t_c / d ln v = {slope:.8}");
        assert!((slope + 0.2).abs() < 1e-6, "{partner:?}: slope {slope}");
    }
}

/// The LAMMPS binary, or None (with a message) when it is absent and not required.
fn lmp() -> Option<std::path::PathBuf> {
    family::peer_binary("lammps", "LAMMPS", lammps::ENV_VAR, "lmp")
}

/// The same collision in LAMMPS, with the law's own deck text (`pair_coeff * * {granular}`,
/// `fix wall/gran granular {granular} yplane 0`): its trajectory (overlap, relative speed).
fn lammps_collision(
    bin: &Path,
    partner: Partner,
    v: f64,
    dt: f64,
    steps: usize,
) -> Vec<(f64, f64)> {
    let law = law(MU);
    let dir = tempfile::tempdir().unwrap();
    let g = gap(v, dt);
    let atoms = match partner {
        Partner::Wall => format!("1 1 {D:e} 1 0 {:.17e} 0\n", 0.5 * D + g),
        _ => format!("1 1 {D:e} 1 0 0 0\n2 1 {D:e} 1 {:.17e} 0 0\n", D + g),
    };
    let n = if partner == Partner::Wall { 1 } else { 2 };
    let data = format!("two bodies\n\n{n} atoms\n1 atom types\n\n-0.01 0.01 xlo xhi\n-0.01 0.01 ylo yhi\n{:e} {:e} zlo zhi\n\nAtoms # sphere\n\n{atoms}", -0.5 * D, 0.5 * D);
    std::fs::write(dir.path().join("data.two"), data).unwrap();
    let mut s = String::from("units si\ndimension 2\nboundary f f p\natom_style sphere\natom_modify map array\ncomm_modify vel yes\nread_data data.two\nset type 1 mass 1e-5\n");
    for (name, value) in law.deck().variables {
        s += &format!("variable {name} equal {value:e}\n");
    }
    let granular = law.lammps_granular();
    s += &format!("pair_style granular\npair_coeff * * {granular}\nneighbor 3e-4 bin\nneigh_modify delay 0 every 1 check yes\ntimestep {dt:.17e}\n");
    let (ov, vr) = match partner {
        Partner::Wall => {
            s += &format!("velocity all set 0 {:e} 0\nfix integrate all nve\nfix base all wall/gran granular {granular} yplane 0 NULL\n", -v);
            (format!("{:e}-y[1]", 0.5 * D), "vy[1]")
        }
        Partner::Mobile => {
            s += &format!(
                "velocity all set 0 0 0\nset atom 2 vx {:e}\nfix integrate all nve\n",
                -v
            );
            (format!("{D:e}-(x[2]-x[1])"), "vx[2]-vx[1]")
        }
        Partner::Immobile => {
            s += &format!("velocity all set 0 0 0\nset atom 2 vx {:e}\ngroup mobile id 2\nfix integrate mobile nve\n", -v);
            (format!("{D:e}-(x[2]-x[1])"), "vx[2]-vx[1]")
        }
    };
    s += &format!("fix planar all enforce2d\nvariable ov equal {ov}\nvariable vr equal {vr}\nfix out all print 1 \"$(v_ov:%.17g) $(v_vr:%.17g)\" file traj.txt screen no\nrun {steps}\n");
    std::fs::write(dir.path().join("in.two"), s).unwrap();
    let st = Command::new(bin)
        .args(["-in", "in.two", "-log", "none", "-screen", "none"])
        .current_dir(dir.path())
        .status()
        .expect("lmp runs");
    assert!(st.success(), "lmp failed");
    let text = std::fs::read_to_string(dir.path().join("traj.txt")).unwrap();
    // fix print writes step 0 first (before the first step): skip it.
    let rows: Vec<(f64, f64)> = text
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| {
            let mut w = l.split_whitespace().map(|x| x.parse::<f64>().unwrap());
            (w.next().unwrap(), w.next().unwrap())
        })
        .collect();
    rows[1..].to_vec()
}

/// Damped (the scene's mu), native against LAMMPS with the same dt and start: both
/// integrate the same velocity-Verlet sequence, so e and t_c agree to the rounding of the
/// trajectories (measured: equal to 12 digits, e = 0.6863 mobile, 0.7832 immobile, 0.8091
/// wall at v = 0.1; 1e-9 relative allowed). A wrong mapping
/// (R_eff of the wall, LAMMPS's `mass_velocity` damping, KN read as E) moves e or t_c by
/// 1e-2 or more.
#[test]
fn damped_collision_agrees_with_lammps() {
    let Some(bin) = lmp() else { return };
    for partner in [Partner::Mobile, Partner::Immobile, Partner::Wall] {
        let v = 0.1;
        let dt = closed_tc(partner, v) / 2000.0;
        let steps = 2600;
        let (tn, en) = collision(&native(partner, v, dt, MU, steps), v, dt);
        let (tl, el) = collision(&lammps_collision(&bin, partner, v, dt, steps), v, dt);
        let tc0 = closed_tc(partner, v);
        println!(
            "{partner:?} v = {v}: native t_c = {tn:.12e} s, e = {en:.12}; LAMMPS t_c = {tl:.12e} s, e = {el:.12}; undamped closed form t_c = {tc0:.6e} s"
        );
        assert!(
            (tn - tl).abs() < 1e-9 * tl,
            "{partner:?}: t_c {tn:e} vs LAMMPS {tl:e}"
        );
        assert!((en - el).abs() < 1e-9, "{partner:?}: e {en} vs LAMMPS {el}");
        assert!(
            en < 1.0 - 1e-3,
            "{partner:?}: the dashpot dissipates (e = {en})"
        );
    }
}

/// The reference Hertz pile (231 particles, g = 0.01, matched stiffness): LAMMPS against
/// native at the same step and with each engine's own stopping rule. The same argument and
/// tolerances as the linear smallg pile (tests/it/lammps.rs): same start, same Verlet
/// sequence, differences from summation order amplified by the slow modes.
#[test]
fn hertz_pile_agrees_with_lammps() {
    let Some(bin) = lmp() else { return };
    let case = Case {
        name: "hertz_bumpy60_L1_20_smallg",
        stress_tol: 2e-9,
        force_tol: 2e-9,
    };
    family::live_cases_agree(&Lammps, "LAMMPS", &bin, &[case], 2e-7);
}

/// LIGGGHTS 3.8 runs the Hertz spring exactly (`hertz/stiffness`, kn = KN) with a dashpot
/// gamma_n meff √(R δ) equal to mu only at the reference overlap: the trajectories differ,
/// so only the static state is compared, on the 45-particle Hertz pile (L1 = 8, velocity
/// Verlet). Measured: LIGGGHTS static by its own rule at step 97 000 (native 68 000), stresses
/// within 2.9e-10 of the largest, same network. Both stop with residuals below 1e-9 m_i g,
/// which moves S by ~1e-8 through the softest mode (λ_min ≈ 4e-3 k): 1e-6 allowed, far below
/// another static state or a lost contact (1e-3 and up).
#[test]
fn small_hertz_pile_static_state_agrees_with_liggghts() {
    let Some(bin) = family::peer_binary("liggghts", "LIGGGHTS", liggghts::ENV_VAR, "liggghts")
    else {
        return;
    };
    let sc = crate::common::load(SMALL, &["pile.l0=9"]);
    let l = liggghts::Liggghts
        .run(&sc, &peer_options(bin))
        .expect("LIGGGHTS run");
    assert!(l.summary.converged, "LIGGGHTS did not converge");
    static_states_agree(&sc, &l, "LIGGGHTS");
}

const SMALL: &str = "hertz_bumpy60_L1_20_smallg";

fn peer_options(bin: std::path::PathBuf) -> PeerOptions {
    PeerOptions {
        binary: Some(bin),
        scene_file: format!("reference/scenes/{SMALL}.toml"),
        ..PeerOptions::default()
    }
}

/// The peer's static state against native's on the same scene: identical networks and
/// stresses within 1e-6 of the largest (argued at each test).
fn static_states_agree(sc: &pilestress::scene::Scene, peer: &ResultSet, title: &str) {
    let nat = solver::run(sc, &RunOptions::default()).expect("native run");
    assert!(nat.summary.converged);
    let (ds, only) = static_state_deviation(&nat, peer);
    println!(
        "{title} Hertz pile L1 = 8: steps native {} {title} {}: stress {ds:.3e}, contacts in one only {only}",
        nat.summary.steps, peer.summary.steps
    );
    assert_eq!(only, 0, "{title}: contact networks differ");
    assert!(ds < 1e-6, "{title}: static stresses differ by {ds:.3e}");
}

/// Largest per-particle |Δσ| (xx, zz, xz) over the largest |σ| of `a`, as the other peers'
/// comparison (`common::stress_deviation`), and the contact networks' symmetric difference.
fn static_state_deviation(a: &ResultSet, b: &ResultSet) -> (f64, usize) {
    let (ds, _) = crate::common::stress_deviation(a, b);
    let (only_a, only_b, _) = crate::common::contact_deviation(a, b);
    (ds, only_a + only_b)
}

/// YADE runs the Hertz spring (Law2_ScGeom_MindlinPhys_Mindlin, young = 1.5 KN, poisson 0)
/// but its dashpot grows as δ^(1/4) (c_n = mu only at the reference overlap): the
/// trajectories differ, so only the static state is compared, on a 45-particle Hertz pile
/// (L1 = 8, small g, well-posed like its L1 = 20 parent). Measured: YADE's residual under
/// pilestress's law stalls at 1.3e-8 m_i g (above static.residual = 1e-9, so its own rule
/// never holds; 5e6 steps, 340 s), while KE/PE falls to 1e-17 and the stresses agree with
/// native to 1e-10 of the largest. So YADE runs 400 000 steps (6x native's 68 000), must be
/// at rest (KE/PE below its threshold), and its stresses must agree within 1e-6 (a stalled
/// residual of 1e-8 m g moves S by ~1e-8 through the softest mode, λ_min ≈ 4e-3 k;
/// another static state or a lost contact is 1e-3 and up).
#[test]
fn small_hertz_pile_static_state_agrees_with_yade() {
    let Some(bin) = pilestress::engines::find_binary(None, yade::ENV_VAR, &["yade"]) else {
        assert!(
            !crate::common::required("yade"),
            "PILESTRESS_REQUIRE_PEERS names yade but no yade was found"
        );
        println!("yade not found: skipping the Hertz pile in YADE (set PILESTRESS_REQUIRE_PEERS=yade to make this a failure)");
        return;
    };
    let sc = crate::common::load(SMALL, &["pile.l0=9", "protocol.integrator=leapfrog"]);
    let mut short = sc.clone();
    short.protocol.max_steps = 400_000;
    let y = yade::Yade
        .run(&short, &peer_options(bin))
        .expect("YADE run");
    let ke = y.summary.criteria[0].value;
    assert!(ke < sc.stop.ke_over_pe, "YADE not at rest: KE/PE = {ke:e}");
    static_states_agree(&sc, &y, "YADE");
}
