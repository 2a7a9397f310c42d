//! The LIGGGHTS adapter: a self-contained deck (`in.pile` + `data.pile`) that runs the same
//! pile as the native solver in LIGGGHTS 3.x, and the parsing of its dumps (the LAMMPS-family
//! layout, shared with the LAMMPS adapter through `dump`).
//!
//! Mapping (measured on Debian's LIGGGHTS 3.8.0; see ../shared/notes/peers.md):
//! - pilestress id i is atom i + 1; our z is LIGGGHTS's y; true 2D (`dimension 2`, periodic z,
//!   `fix enforce2d`).
//! - Masses: `set type T mass M` per type, exactly the pilestress masses (the data file's
//!   density column is the 2D density m/(pi r^2) as well, so either way the mass is exact;
//!   the dumped mass is checked against the scene's).
//! - Pairs: `pair_style gran model hooke/stiffness tangential no_history absolute_damping on
//!   tangential_damping off` with `fix property/global` kn = k, gamman_abs = mu and zero
//!   kt, gammat_abs, coefficientFriction: F_n = k δ − mu v_n, unclipped (`limitForce on`
//!   only if the scene clips), no tangential force. Measured: a head-on collision of two
//!   mobile particles at dt = 1e-5 gives e = 0.196199, as LAMMPS and the native solver.
//! - Immobile particles are in no integrating fix and excluded from the neighbour list
//!   among themselves; the flat base is a `wall/gran` `yplane` with the same model; x-held
//!   particles have their x force zeroed (`setforce 0 NULL NULL`).
//! - Velocity Verlet (`fix nve/sphere`: frictionless, so the torque and the spin stay 0),
//!   gravity g·min(n/N, 1) at step n.
//! - Stopping rule: LIGGGHTS has no `fix halt`, so the deck runs the ramp in one `run`, then
//!   `run ... upto pre no post no` chunks of `static.check_every` steps in a label/if/jump
//!   loop. The criteria are printed to `checks.txt` at every check (`fix print`) and the
//!   decision is stored by a `fix ave/time` before the previous-stress store updates.
//!   Restarting a run could perturb the velocity-Verlet sequence (a setup re-evaluating
//!   dashpot forces with the full-step velocity, or a neighbour rebuild changing the
//!   summation order). Measured: with `pre no` the chunked run matches LAMMPS's single
//!   uninterrupted run (fix halt) of bumpy60_L1_20_smallg at step 386000 to 3e-16 of the
//!   largest stress, i.e. bit for bit up to output rounding; whereas replacing the chunks by
//!   one `run` with a full setup at the end of the ramp moves the state by 1e-10 (the pile's
//!   slow modes amplify any rounding change). On figt_bumpy60_L1_20_vacancy_R7 the two
//!   codes differ by 4.9e-11 at step 405000, the size of their distances to native there
//!   (LAMMPS 4.7e-11; LIGGGHTS 1.1e-10 at its own stop step 400000).
//!   The pair PE in KE/PE is the lower bound k (Σδ)(mean δ)/2 ≤ Σ k δ²/2 (LIGGGHTS 3.8's
//!   `compute reduce` has no sumsq and pair gran tallies no energy): a stricter criterion;
//!   the exact ratio at the final state is recorded in the result's notes.
//! - After the loop a `run 0` re-evaluates forces at the final positions and full-step
//!   velocities (as the native observables do) and writes the final dumps at full precision.

use super::dump::{self, Frame};
use super::lammps_family::{
    self as family, num, Dialect, Identity, ATOMS_DUMP, CHECKS, CONTACTS_DUMP, SCREEN,
};
pub use super::lammps_family::{Deck, DATA, INPUT};
use super::process;
use super::{Binary, PeerOptions, PeerState};
use crate::error::Result;
use crate::observe::Contact;
use crate::scene::build::{self, InitialState};
use crate::scene::Scene;
use std::fmt::Write as _;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

/// Environment variable naming the `liggghts` binary.
pub const ENV_VAR: &str = "PILESTRESS_LIGGGHTS";

/// Columns of `compute pair/gran/local pos id force delta` (fixed by LIGGGHTS's code):
/// x1 y1 z1 x2 y2 z2 id1 id2 periodic-flag fx fy fz delta, force on id1 from id2.
const PAIR_COLUMNS: usize = 13;

pub struct Liggghts;

impl Dialect for Liggghts {
    const ID: Identity = Identity {
        bin: Binary {
            engine: "liggghts",
            title: "LIGGGHTS",
            env_var: ENV_VAR,
            names: &["liggghts", "lmp_auto"],
            flag: "liggghts",
            package: "liggghts",
        },
        integrate_fix: "nve/sphere",
        // LIGGGHTS runs with `-log none` (see `command`): the screen output is the log.
        log: SCREEN,
        log_name: "the screen output",
        variables: "variables",
        // Hertz runs with `hertz/stiffness`, whose dashpot differs (see `hertz_gamma_n`).
        no_hertz: None,
    };
    fn deck(scene: &Scene, init: &InitialState) -> Result<Deck> {
        deck(scene, init)
    }
    fn version_of(binary: &Path, limit: Duration) -> Result<Option<String>> {
        version_of(binary, limit)
    }
    fn check_scene(scene: &Scene) -> Result<()> {
        family::friction::liggghts_check(scene)
    }
    fn check_options(opts: &PeerOptions) -> Result<()> {
        if opts.mpi.is_some_and(|n| n > 1) {
            return Err(family::engine_err(
                "liggghts",
                "engine liggghts runs on one process only (--mpi is for lammps)".into(),
                String::new(),
            ));
        }
        Ok(())
    }
    fn command(binary: &Path, _opts: &PeerOptions) -> Command {
        // Unbuffered, and no log file: some fatal errors abort through MPI and would lose
        // buffered output, so the screen (kept in screen.txt) is the log.
        let mut cmd = if Path::new("/usr/bin/stdbuf").is_file() {
            let mut c = Command::new("/usr/bin/stdbuf");
            c.args(["-o0", "-e0"]).arg(binary);
            c
        } else {
            Command::new(binary)
        };
        cmd.args(["-in", INPUT, "-log", "none"]);
        cmd
    }
    /// LIGGGHTS can report an ERROR and still exit 0 on some paths.
    /// The masses must be the pilestress masses (a wrong density or `set` would show here).
    fn check_atoms(init: &InitialState, atoms: &Frame, arr: &dump::AtomArrays) -> Result<()> {
        for i in 0..init.len() {
            let (a, b) = (arr.mass[i], init.mass[i]);
            if (a - b).abs() > 1e-12 * b.abs() {
                // The row of atom i + 1 (atom_arrays found each id once).
                let id = atoms.columns_of(&["id"])?[0];
                let row = atoms
                    .rows
                    .iter()
                    .position(|r| r[id] == (i + 1) as f64)
                    .unwrap_or(0);
                return Err(atoms.row_error(
                    row,
                    format!("atom {} has mass {a} where the scene has {b}", i + 1),
                ));
            }
        }
        Ok(())
    }
    fn pair_contacts(
        init: &InitialState,
        arr: &dump::AtomArrays,
        cont: &Frame,
    ) -> Result<Vec<Contact>> {
        let n = init.len();
        let names: Vec<String> = (1..=PAIR_COLUMNS).map(|c| format!("c_pg[{c}]")).collect();
        let refs: Vec<&str> = names.iter().map(String::as_str).collect();
        let cc = cont.columns_of(&refs)?;
        dump::check_unique_pairs(cont, (cc[6], cc[7]))?;
        let mut contacts = Vec::new();
        for (k, r) in cont.rows.iter().enumerate() {
            // Columns 7, 8: ids; 10, 11: force on id1 (x, y); 13: overlap delta.
            let (fx, fy) = (r[cc[9]], r[cc[10]]);
            let delta = r[cc[12]];
            let a = dump::as_index(r[cc[6]], cont, k, "contact atom id")?;
            let b = dump::as_index(r[cc[7]], cont, k, "contact atom id")?;
            if a == 0 || b == 0 || a > n || b > n {
                return Err(
                    cont.row_error(k, format!("contact ({a}, {b}) names atoms outside 1..{n}"))
                );
            }
            // Signed normal force (> 0 repulsive): the force on id1 along id2 → id1.
            let (dx, dz) = (arr.x[a - 1] - arr.x[b - 1], arr.z[a - 1] - arr.z[b - 1]);
            let rr = (dx * dx + dz * dz).sqrt();
            let fn_ = if rr > 0.0 {
                (fx * dx + fy * dz) / rr
            } else {
                0.0
            };
            if let Some(c) = dump::pair_contact(
                cont,
                k,
                (r[cc[6]], r[cc[7]]),
                (fx, fy),
                fn_,
                |_, _| delta,
                arr,
            )? {
                contacts.push(c);
            }
        }
        Ok(contacts)
    }
    fn finish(st: &mut PeerState, _atoms: &Frame, _opts: &PeerOptions) -> Result<()> {
        // How much stricter the in-deck KE/PE was: its PE bound against the exact pair PE.
        let deltas: Vec<f64> = st
            .contacts
            .iter()
            .filter(|c| c.j >= 0)
            .map(|c| c.overlap)
            .collect();
        if !deltas.is_empty() {
            let sum: f64 = deltas.iter().sum();
            let sq: f64 = deltas.iter().map(|d| d * d).sum();
            let bound = sum * sum / deltas.len() as f64;
            st.notes.push(format!(
                "KE/PE in LIGGGHTS used the pair-PE lower bound k (sum delta)(mean delta)/2 = {:.4} of the exact k sum delta^2/2 at the final state",
                bound / sq
            ));
        }
        st.notes.push(
            "criteria evaluated inside LIGGGHTS: residual and stress from the step's forces (half-step velocity); checks between `run ... pre no post no` chunks of static.check_every steps (no fix halt in LIGGGHTS)".into(),
        );
        Ok(())
    }
}

/// LIGGGHTS 3.8 has no Hertz model with a constant dashpot: `hertz/stiffness` damps with
/// gamma_n meff sqrt(R delta) (normal_model_hertz_stiffness.h) and `hertz` with 2 sqrt(5/6)
/// beta sqrt(2 Y sqrt(R delta) meff). Its spring is exact, so a Hertz scene runs with
/// `hertz/stiffness` and gamma_n such that the dashpot equals mu for two mobile d0 discs
/// (meff = m0/2, R = d0/4) at the law's reference overlap: the trajectory differs, the
/// static state does not (compared on it, tests/it/hertz.rs). None for other laws.
pub fn hertz_gamma_n(scene: &Scene) -> Option<f64> {
    match build::contact_law(scene).normal {
        crate::model::law::Normal::Hertz(h) => {
            let mat = &scene.material;
            let (meff, r) = (0.5 * mat.mass, 0.25 * mat.d0);
            Some(h.mu / (meff * (r * h.delta_ref).sqrt()))
        }
        _ => None,
    }
}

/// Refuse what the deck cannot reproduce, before anything runs.
pub fn check_supported(scene: &Scene) -> Result<()> {
    family::check_supported(&Liggghts::ID, scene)?;
    family::friction::liggghts_check(scene)
}

/// Build the deck for a scene (positions after `build` and `jitter`).
pub fn deck(scene: &Scene, init: &InitialState) -> Result<Deck> {
    check_supported(scene)?;
    let name = scene.display_name();
    let data = family::data_file(
        init,
        &format!("LIGGGHTS data file of pilestress scene {name}: ids = pilestress id + 1, y = pilestress z, density = 2D density m/(pi r^2) (masses are also set in {INPUT})"),
        "Atoms",
        |i| {
            let r = 0.5 * init.diameter[i];
            num(init.mass[i] / (std::f64::consts::PI * r * r))
        },
    );

    let (_, kinds) = family::atom_types(init);
    let nt = kinds.len();
    let law = build::contact_law(scene);
    let mut deck = law.deck();
    family::friction::liggghts_properties(scene, &mut deck.liggghts_properties);
    let every = scene.stop.check_every.max(1);
    let c0 = family::first_check(scene);
    let flat = init.walls.bottom.is_some();
    let zw = init.walls.bottom.unwrap_or(0.0);
    let has_fixed = init.info.iter().any(|p| p.fixed);
    let has_xheld = init.info.iter().any(|p| p.x_fixed);
    // Model keywords follow the model names in pair_style, but come after the wall style
    // and its arguments in fix wall/gran (the LIGGGHTS 3.8 parser insists on that order).
    let (model_names, model_keywords) =
        family::friction::liggghts_model(scene, deck.liggghts_model, &law.liggghts_keywords());
    let model = format!("{model_names} {model_keywords}");
    let pair_values = |v: &str| vec![v; nt * nt].join(" ");

    let mut s = String::new();
    macro_rules! w { ($($t:tt)*) => { let _ = writeln!(s, $($t)*); } }
    family::preamble(
        &mut s,
        &Liggghts::ID,
        scene,
        &format!("stdbuf -o0 -e0 liggghts -in {INPUT} -log none"),
        &["communicate     single vel yes", "newton          off"],
    );
    w!("# Masses per type, exactly the pilestress masses.");
    family::set_masses(&mut s, &kinds);
    if has_fixed {
        w!(
            "group           immobile type {}",
            family::type_list(&kinds, 0)
        );
        w!("group           mobile subtract all immobile");
    } else {
        // LIGGGHTS 3.8 has no `group ID empty`: without immobile particles every type is mobile.
        let all: Vec<String> = (1..=kinds.len()).map(|t| t.to_string()).collect();
        w!("group           mobile type {}", all.join(" "));
    }
    if has_xheld {
        w!(
            "group           xheld type {}",
            family::type_list(&kinds, 2)
        );
    }
    w!("");
    w!("# Contact law: {} for every type pair", law.describe(num));
    family::law_variables(&mut s, scene);
    let gamma_n = hertz_gamma_n(scene);
    for (id, property, value) in &deck.liggghts_properties {
        let value = if *property == "gamman" {
            gamma_n
        } else {
            *value
        };
        let v = value.map_or_else(|| "0".to_string(), num);
        w!(
            "fix             {id} all property/global {property} peratomtypepair {nt} {}",
            pair_values(&v)
        );
    }
    w!("pair_style      gran {model}");
    w!("pair_coeff      * *");
    family::neighbors_integration_gravity(&mut s, &Liggghts::ID, scene, init, "nve/sphere");
    if flat {
        w!(
            "# Flat base: a plane at y = {} with the same model (the wall has material type 1;",
            num(zw)
        );
        w!("# all type pairs share the constants).");
        w!(
            "fix             base all wall/gran {model_names} primitive type 1 yplane {} {model_keywords}",
            num(zw)
        );
    }
    criteria(&mut s, scene, init, every, c0);
    rule_loop_and_final_state(&mut s, scene, every, c0);
    Ok(Deck { input: s, data })
}

/// The stopping rule's criteria, evaluated inside LIGGGHTS: (1) KE/PE with the pair-PE
/// bound, (2) the residual, (3) the stress change, and the decision.
fn criteria(s: &mut String, scene: &Scene, init: &InitialState, every: u64, c0: u64) {
    macro_rules! w { ($($t:tt)*) => { let _ = writeln!(s, $($t)*); } }
    let flat = init.walls.bottom.is_some();
    let zw = init.walls.bottom.unwrap_or(0.0);
    family::side_walls_and_rule_heading(s, init, every, c0);
    w!("# Contacts (defined before the first run): x1 y1 z1 x2 y2 z2 id1 id2 periodic fx fy fz delta");
    w!("compute         pg all pair/gran/local pos id force delta");
    w!("# (1) kinetic / elastic energy. compute reduce has no sumsq in LIGGGHTS 3.8 and pair gran");
    let (pe_comment, pe) = build::contact_law(scene).deck().liggghts_pair_pe;
    w!("{pe_comment}");
    w!("compute         ke mobile ke");
    w!("compute         rad all property/atom radius");
    w!("compute         dsum all reduce sum c_pg[13]");
    w!("compute         dave all reduce ave c_pg[13]");
    if flat {
        family::wall_energy(s, scene, zw);
        w!("variable        pe equal {pe}+c_pew");
    } else {
        w!("variable        pe equal {pe}");
    }
    family::residual_and_stress(
        s,
        scene,
        flat,
        [
            "# -stress/atom (pair part; LIGGGHTS order xx yy zz xy xz yz) / V, plus the wall contact.",
            "compute         S all stress/atom pair",
        ],
    );
    family::stress_change_and_decision(
        s,
        &Liggghts::ID,
        scene,
        every,
        "the print and the decision",
    );
}

/// The runs: step 0, the ramp in one run, then chunks of `every` steps until the rule
/// holds or `max_steps` (no fix halt in LIGGGHTS), then the final state's dumps.
fn rule_loop_and_final_state(s: &mut String, scene: &Scene, every: u64, c0: u64) {
    macro_rules! w { ($($t:tt)*) => { let _ = writeln!(s, $($t)*); } }
    let pr = &scene.protocol;
    w!("# Initialise LIGGGHTS's compute bookkeeping at step 0 (fix store/state cannot be");
    w!("# created before the first run); forces at rest, so the dynamics is untouched.");
    w!("thermo_style    custom step");
    w!("run             0 post no");
    w!("fix             checks all print {every} \"${{step_}} ${{kepe}} ${{resid}} ${{dsig}}\" file {CHECKS} screen no title \"# step ke_over_pe residual stress_change\"");
    w!("variable        step_ equal step");
    w!("# the decision of the last check, read between runs");
    w!("fix             decide all ave/time {every} 1 {every} v_done");
    w!("fix             prev all store/state {every} v_sxx v_syy v_sxy");
    w!("thermo          {every}");
    w!("thermo_style    custom step v_gnow c_ke v_pe v_kepe v_resid v_dsig");
    w!("thermo_modify   norm no");
    let first = c0.min(pr.max_steps);
    w!("# the ramp in one run, up to the first check (step {first})");
    w!("run             {first}");
    w!("# then runs of {every} steps until the rule holds or protocol.max_steps = {} (no fix halt in LIGGGHTS)", pr.max_steps);
    w!(
        "variable        nextstep equal (step+{every}<{m})*(step+{every})+(step+{every}>={m})*{m}",
        m = pr.max_steps
    );
    w!("variable        decided equal f_decide");
    w!("label           checkloop");
    w!(
        "if              \"${{step_}} >= {} || ${{decided}} > 0.5\" then \"jump SELF finish\"",
        pr.max_steps
    );
    w!("run             ${{nextstep}} upto pre no post no");
    w!("jump            SELF checkloop");
    w!("label           finish");
    w!("");
    w!("# ---- final state: forces at the final positions and full-step velocities ----");
    w!("dump            atoms all custom 1 {ATOMS_DUMP} id type x y vx vy fx fy radius mass c_S[1] c_S[2] c_S[4]");
    w!("dump_modify     atoms sort id format \"%d %d %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g\"");
    let cols: Vec<String> = (1..=PAIR_COLUMNS).map(|c| format!("c_pg[{c}]")).collect();
    w!(
        "dump            contacts all local 1 {CONTACTS_DUMP} {}",
        cols.join(" ")
    );
    w!(
        "dump_modify     contacts format \"{}\"",
        vec!["%.17g"; PAIR_COLUMNS].join(" ")
    );
    w!("unfix           checks");
    w!("unfix           decide");
    w!("unfix           prev");
    w!("thermo_style    custom step c_ke v_pe");
    w!("run             0 post no");
}

/// Version from the `liggghts -h` banner, e.g. "LIGGGHTS-PUBLIC 3.8.0" (with `-log none`:
/// plain `-h` writes log.liggghts into the current folder).
pub fn version_of(binary: &Path, limit: Duration) -> Result<Option<String>> {
    let (_, text) = process::probe(binary, &["-log", "none", "-h"], limit)
        .map_err(|f| family::engine_err("liggghts", f.to_string(), String::new()))?;
    Ok(text
        .lines()
        .find_map(|l| {
            let l = l.trim();
            l.strip_prefix("LIGGGHTS (Version ")
                .map(|v| v.split([',', ')']).next().unwrap_or(v).trim().to_string())
        })
        .map(|v| {
            if v.starts_with("LIGGGHTS") {
                v
            } else {
                format!("LIGGGHTS {v}")
            }
        }))
}

#[cfg(test)]
mod tests {
    use super::super::lammps_family::tiny_scene as scene;
    use super::*;
    use crate::scene::build;
    use crate::scene::IntegratorKind;

    #[test]
    fn deck_has_exact_masses_frictionless_law_and_check_loop() {
        let mut sc = scene();
        let init = build::initial_state(&sc).unwrap();
        let d = deck(&sc, &init).unwrap();
        assert!(d.input.contains("set             type 1 mass 1e-5"));
        assert!(d
            .input
            .contains("absolute_damping on tangential_damping off limitForce off"));
        assert!(d
            .input
            .contains("kt all property/global kt peratomtypepair 2 0 0 0 0"));
        assert!(d
            .input
            .contains("neigh_modify    exclude group immobile immobile"));
        // The ramp ends at 1500; the first check is at 2000, then chunks of 1000 steps.
        assert!(d.input.contains("run             2000\n"));
        assert!(d
            .input
            .contains("run             ${nextstep} upto pre no post no"));
        assert!(d.data.contains("6 atoms"));
        sc.protocol.integrator = IntegratorKind::Gear5;
        let e = deck(&sc, &init).unwrap_err().to_string();
        assert!(
            e.contains("supports only protocol.integrator = verlet"),
            "{e}"
        );
    }
}
