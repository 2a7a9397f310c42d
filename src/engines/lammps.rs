//! The LAMMPS adapter: a self-contained deck (`in.pile` + `data.pile`) that runs the same
//! pile as the native solver, and the parsing of its dumps into the common schema.
//!
//! Mapping (see ../shared/notes/peers.md for the measured facts behind each line):
//! - pilestress id i is LAMMPS atom i + 1; our z is LAMMPS's y; `dimension 2`, periodic z.
//! - Masses are set per atom type with `set type T mass M` because `read_data` would use the
//!   sphere volume; types group particles by role (immobile, mobile, x-held) and diameter.
//! - Pairs: `pair_style granular`, `hooke k mu`, `damping velocity` (F_n = k δ − mu v_n),
//!   zero tangential force; `limit_damping` only if the scene clips attractive forces.
//! - Immobile particles are in no integrating fix; the flat base is a `wall/gran` plane with
//!   the same law; x-held particles have their x force zeroed (`setforce 0 NULL NULL`).
//! - Velocity Verlet (`fix nve`), gravity g·min(n/N, 1) at step n.
//! - The stopping rule runs inside one uninterrupted `run` through `fix halt`, so the
//!   trajectory is the same velocity-Verlet sequence as the native one (chunked runs would
//!   re-evaluate forces with full-step velocities at every chunk boundary). The three
//!   criteria are printed to `checks.txt` at every check; `held_since` is rebuilt from it.
//!   Differences to the native evaluation, all in the criterion values and not in the
//!   dynamics: the pair part of PE is Σ f_n²/(2k) (LAMMPS gives no overlap per contact;
//!   the dashpot part is ~mu v_n/(k δ) ≈ 1e-7 relative at the thresholds), and the
//!   residual and per-particle stress use the step's forces, which see the half-step
//!   velocity (native: full-step; the difference is γ dt/2 ≈ 1 % of the residual itself).
//! - After the halt a `run 0` re-evaluates forces at the final positions and full-step
//!   velocities (as the native observables do) and writes the final dumps at full precision.

use super::dump::{self, Frame};
use super::lammps_family::{
    self as family, num, Dialect, Identity, ATOMS_DUMP, CHECKS, CONTACTS_DUMP,
};
pub use super::lammps_family::{Deck, DATA, INPUT};
use super::process;
use super::{Binary, PeerOptions, PeerState};
use crate::error::Result;
use crate::observe::{self, Contact};
use crate::scene::build::{self, InitialState};
use crate::scene::Scene;
use std::fmt::Write as _;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

/// Environment variable naming the `lmp` binary.
pub const ENV_VAR: &str = "PILESTRESS_LMP";
/// The LAMMPS log of a run (kept beside the result as `lammps.log`).
pub const LOG: &str = "log.lammps";

pub struct Lammps;

impl Dialect for Lammps {
    const ID: Identity = Identity {
        bin: Binary {
            engine: "lammps",
            title: "LAMMPS",
            env_var: ENV_VAR,
            names: &["lmp", "lmp_serial", "lmp_mpi"],
            flag: "lmp",
            package: "lammps",
        },
        integrate_fix: "nve",
        log: LOG,
        log_name: "the log",
        variables: "LAMMPS variables",
        no_hertz: None,
    };
    fn deck(scene: &Scene, init: &InitialState) -> Result<Deck> {
        deck(scene, init)
    }
    fn version_of(binary: &Path, limit: Duration) -> Result<Option<String>> {
        version_of(binary, limit)
    }
    fn command(binary: &Path, opts: &PeerOptions) -> Command {
        let mut cmd = match opts.mpi {
            Some(np) if np > 1 => {
                let mut c = Command::new("mpirun");
                c.args(["--allow-run-as-root", "-np", &np.to_string()])
                    .arg(binary);
                c
            }
            _ => Command::new(binary),
        };
        cmd.args(["-nocite", "-in", INPUT, "-log", LOG]);
        cmd
    }
    fn pair_contacts(
        _init: &InitialState,
        arr: &dump::AtomArrays,
        cont: &Frame,
    ) -> Result<Vec<Contact>> {
        let cc = cont.columns_of(&[
            "c_pp[1]", "c_pp[2]", "c_pl[1]", "c_pl[2]", "c_pl[3]", "c_pl[4]",
        ])?;
        dump::check_unique_pairs(cont, (cc[0], cc[1]))?;
        // A frictional deck adds the tangential force on the first atom (p1, p2).
        let tangential = if cont.columns.iter().any(|c| c == "c_pl[6]") {
            Some(cont.columns_of(&["c_pl[6]", "c_pl[7]"])?)
        } else {
            None
        };
        let mut contacts = Vec::new();
        for (k, r) in cont.rows.iter().enumerate() {
            // LAMMPS gives the distance; the overlap follows from the diameters.
            let dist = r[cc[2]];
            let d = &arr.diameter;
            // (frictionless: the normal force as read, no `+ 0.0` that would turn -0 into 0)
            let force = match &tangential {
                Some(t) => (r[cc[4]] + r[t[0]], r[cc[5]] + r[t[1]]),
                None => (r[cc[4]], r[cc[5]]),
            };
            if let Some(c) = dump::pair_contact(
                cont,
                k,
                (r[cc[0]], r[cc[1]]),
                force,
                r[cc[3]],
                |i, j| 0.5 * (d[i] + d[j]) - dist,
                arr,
            )? {
                contacts.push(c);
            }
        }
        Ok(contacts)
    }
    fn finish(st: &mut PeerState, atoms: &Frame, opts: &PeerOptions) -> Result<()> {
        let (same, ours, at) = stress_atom_discrepancy(atoms, st)?;
        st.notes.push(format!(
            "cross-check: LAMMPS stress/atom (pair part) vs the dumped contacts: largest difference {same:.3e} of the largest component in LAMMPS's convention (half branch vector), {ours:.3e} against pilestress's sigma*V (particle {at}; differs where discs of unequal diameter touch)"
        ));
        st.notes.push(
            "criteria evaluated inside LAMMPS: pair PE as sum f_n^2/(2k), residual and stress from the step's forces (half-step velocity)".into(),
        );
        if let Some(np) = opts.mpi {
            st.notes.push(format!("run under mpirun -np {np}"));
        }
        Ok(())
    }
}

/// Refuse what the deck cannot reproduce, before anything runs.
pub fn check_supported(scene: &Scene) -> Result<()> {
    family::check_supported(&Lammps::ID, scene)
}

/// Build the deck for a scene (positions after `build` and `jitter`).
pub fn deck(scene: &Scene, init: &InitialState) -> Result<Deck> {
    check_supported(scene)?;
    let name = scene.display_name();
    let data = family::data_file(
        init,
        &format!("LAMMPS data file of pilestress scene {name}: ids = pilestress id + 1, y = pilestress z (density column unused: masses are set in {INPUT})"),
        "Atoms # sphere",
        |_| "1".into(),
    );

    let (_, kinds) = family::atom_types(init);
    let law = build::contact_law(scene);
    let (pe_comment, pe) = law.deck().lammps_pair_pe;
    let pr = &scene.protocol;
    let every = scene.stop.check_every;
    let c0 = family::first_check(scene);
    let flat = init.walls.bottom.is_some();
    let zw = init.walls.bottom.unwrap_or(0.0);
    let has_fixed = init.info.iter().any(|p| p.fixed);
    let has_xheld = init.info.iter().any(|p| p.x_fixed);
    let granular = family::friction::lammps_granular(scene)?;
    let friction = family::friction::of(scene).is_some();

    let mut s = String::new();
    macro_rules! w { ($($t:tt)*) => { let _ = writeln!(s, $($t)*); } }
    family::preamble(
        &mut s,
        &Lammps::ID,
        scene,
        &format!("lmp -in {INPUT}"),
        &["comm_modify     vel yes"],
    );
    w!("# Masses per type: read_data would use the sphere volume even in 2D.");
    family::set_masses(&mut s, &kinds);
    if has_fixed {
        w!(
            "group           immobile type {}",
            family::type_list(&kinds, 0)
        );
    } else {
        w!("group           immobile empty");
    }
    w!("group           mobile subtract all immobile");
    if has_xheld {
        w!(
            "group           xheld type {}",
            family::type_list(&kinds, 2)
        );
    }
    w!("");
    w!("# Contact law: {}", law.describe(num));
    family::law_variables(&mut s, scene);
    w!("pair_style      granular");
    w!("pair_coeff      * * {granular}");
    let fix = family::friction::lammps_integrate_fix(scene);
    family::neighbors_integration_gravity(&mut s, &Lammps::ID, scene, init, fix);
    if flat {
        w!(
            "# Flat base: a plane at y = {} with the same spring and dashpot (infinite mass).",
            num(zw)
        );
        // With friction `contacts` keeps the wall's force per atom (its tangential part).
        let contacts = if friction { " contacts" } else { "" };
        w!(
            "fix             base all wall/gran granular {granular} yplane {} NULL{contacts}",
            num(zw)
        );
    }
    family::side_walls_and_rule_heading(&mut s, init, every, c0);
    w!("# (1) kinetic / elastic energy; {pe_comment}");
    w!("compute         ke mobile ke");
    w!("# (atom-style variables cannot read the radius directly)");
    w!("compute         rad all property/atom radius");
    // fx fy fz are the normal part; p1 p2 p3 p4 the tangential force on the first atom.
    let tangential = if friction { " p1 p2 p3 p4" } else { "" };
    w!("compute         pl all pair/local dist force fx fy fz{tangential} cutoff radius");
    w!("compute         pp all property/local patom1 patom2 cutoff radius");
    if law.uses_reff() {
        w!("compute         fsum all reduce sum c_pl[2]");
        w!("compute         fave all reduce ave c_pl[2]");
    } else {
        w!("compute         fn2 all reduce sumsq c_pl[2]");
    }
    if flat {
        family::wall_energy(&mut s, scene, zw);
        w!("variable        pe equal {pe}+c_pew");
    } else {
        w!("variable        pe equal {pe}");
    }
    family::residual_and_stress(
        &mut s,
        scene,
        flat,
        [
            "# -stress/atom (pair part) / V, plus the bottom-wall contact for a flat base.",
            "compute         S all stress/atom NULL pair",
        ],
    );
    family::stress_change_and_decision(&mut s, &Lammps::ID, scene, every, "the halt test");
    w!("fix             checks all print {every} \"$(step) $(v_kepe:%.17g) $(v_resid:%.17g) $(v_dsig:%.17g)\" file {CHECKS} screen no title \"# step ke_over_pe residual stress_change\"");
    w!("fix             halt all halt {every} v_done > 0.5 error continue message yes");
    w!("fix             prev all store/state {every} v_sxx v_syy v_sxy");
    w!("");
    w!("thermo          {every}");
    w!("thermo_style    custom step v_gnow c_ke v_pe v_kepe v_resid v_dsig");
    w!("thermo_modify   norm no");
    w!("# at most protocol.max_steps = {} steps", pr.max_steps);
    w!("run             {} upto", pr.max_steps);
    w!("");
    final_state(&mut s, friction, flat);
    Ok(Deck { input: s, data })
}

/// After the halt: the final dumps (with friction the spin, the wall fix's per-atom force
/// and the tangential pair forces) and a `run 0` that evaluates the forces at the final
/// positions and full-step velocities.
fn final_state(s: &mut String, friction: bool, flat: bool) {
    macro_rules! w { ($($t:tt)*) => { let _ = writeln!(s, $($t)*); } }
    w!("# ---- final state: forces at the final positions and full-step velocities ----");
    let extra = match (friction, flat) {
        (false, _) => "",
        (true, false) => " omegaz",
        (true, true) => " omegaz f_base[1] f_base[2] f_base[3]",
    };
    w!("dump            atoms all custom 1 {ATOMS_DUMP} id type x y vx vy fx fy radius mass c_S[1] c_S[2] c_S[4]{extra}");
    w!("dump_modify     atoms format float %.17g sort id");
    let extra = if friction { " c_pl[6] c_pl[7]" } else { "" };
    w!("dump            contacts all local 1 {CONTACTS_DUMP} c_pp[1] c_pp[2] c_pl[1] c_pl[2] c_pl[3] c_pl[4]{extra}");
    w!("dump_modify     contacts format float %.17g");
    w!("unfix           halt");
    w!("unfix           checks");
    w!("unfix           prev");
    w!("thermo_style    custom step c_ke v_pe");
    w!("run             0 post no");
}

/// Version line of the `lmp -h` banner, e.g. "LAMMPS 29 Sep 2021 - Update 2".
pub fn version_of(binary: &Path, limit: Duration) -> Result<Option<String>> {
    let (_, text) = process::probe(binary, &["-h"], limit)
        .map_err(|f| family::engine_err("lammps", f.to_string(), String::new()))?;
    Ok(text
        .lines()
        .find_map(|l| l.split_once("Simulator - ").map(|(_, v)| v.trim()))
        .map(|v| format!("LAMMPS {v}")))
}

/// LAMMPS's `stress/atom` (pair part) against the same moment computed from the dumped
/// contacts: (largest difference in LAMMPS's own convention, largest difference to
/// pilestress's σ·V, particle of the latter), both relative to the largest component.
///
/// LAMMPS splits each contact at half the branch vector: stress/atom = Σ (dist/2) n ⊗ f_i
/// (f_i the force on i, n from i to j; compression negative). pilestress uses
/// q = (r_i − δ/2) n, the same for equal discs, so the second number is rounding except at
/// particles touching a disc of another diameter (flat-base boundary particles).
fn stress_atom_discrepancy(atoms: &Frame, st: &PeerState) -> Result<(f64, f64, usize)> {
    let cols = atoms.columns_of(&["id", "c_S[1]", "c_S[2]", "c_S[4]"])?;
    let n = st.x.len();
    let pairs: Vec<Contact> = st.contacts.iter().filter(|c| c.j >= 0).cloned().collect();
    let radius: Vec<f64> = st.diameter.iter().map(|d| 0.5 * d).collect();
    let ours = observe::moment_sums(&radius, &pairs);
    // LAMMPS's xy is Σ del_x f_y / 2, not symmetrised: with tangential forces the moment
    // is not symmetric, so the frictional comparison takes the x-branch, z-force part
    // (frictionless: the symmetric part, as always, same bytes in the note).
    let friction = pairs.iter().any(|c| c.ft != 0.0);
    let mut half = vec![[0.0f64; 3]; n];
    for c in &pairs {
        let j = c.j as usize;
        let h = 0.5 * (radius[c.i] + radius[j] - c.overlap);
        let xz = if friction {
            h * c.nx * c.fz
        } else {
            0.5 * h * (c.nx * c.fz + c.nz * c.fx)
        };
        let t = [h * c.nx * c.fx, h * c.nz * c.fz, xz];
        for k in 0..3 {
            half[c.i][k] += t[k];
            half[j][k] += t[k];
        }
    }
    let (mut worst_half, mut worst_ours, mut at) = (0.0f64, 0.0f64, 0);
    let mut scale: f64 = 0.0;
    for r in &atoms.rows {
        for c in 1..4 {
            scale = scale.max(r[cols[c]].abs());
        }
    }
    for (k, r) in atoms.rows.iter().enumerate() {
        let i = dump::as_index(r[cols[0]], atoms, k, "atom id")?.saturating_sub(1);
        if i >= n {
            continue;
        }
        let m = &ours[i];
        let o = [
            m[0],
            m[1],
            if friction { m[2] } else { 0.5 * (m[2] + m[3]) },
        ];
        for c in 0..3 {
            let l = r[cols[c + 1]];
            worst_half = worst_half.max((half[i][c] - l).abs());
            let d = (o[c] - l).abs();
            if d > worst_ours {
                worst_ours = d;
                at = i;
            }
        }
    }
    let s = if scale > 0.0 { scale } else { 1.0 };
    Ok((worst_half / s, worst_ours / s, at))
}

#[cfg(test)]
mod tests {
    use super::super::lammps_family::tiny_scene as scene;
    use super::*;
    use crate::scene::build;
    use crate::scene::IntegratorKind;

    #[test]
    fn deck_refuses_other_integrators_and_sets_masses_per_type() {
        let mut sc = scene();
        let init = build::initial_state(&sc).unwrap();
        let d = deck(&sc, &init).unwrap();
        assert!(d.input.contains("set             type 1 mass 1e-5"));
        assert!(d.data.contains("6 atoms"));
        sc.protocol.integrator = IntegratorKind::Gear5;
        let e = deck(&sc, &init).unwrap_err().to_string();
        assert!(
            e.contains("supports only protocol.integrator = verlet"),
            "{e}"
        );
    }
}
