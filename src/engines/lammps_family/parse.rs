//! Reading what a LAMMPS-family run left in its work folder: the final dumps into a peer
//! state and `checks.txt` into the stopping rule's criteria (the native detector's
//! bookkeeping replayed).

use super::deck::first_check;
use super::{Dialect, ATOMS_DUMP, CHECKS, CONTACTS_DUMP, SCREEN, TAIL};
use crate::engines::dump::{self, Frame};
use crate::engines::{process, PeerOptions, PeerState};
use crate::error::{Error, Result};
use crate::io::Criterion;
use crate::observe::Contact;
use crate::scene::build::InitialState;
use crate::scene::Scene;
use std::path::Path;

/// Tail of the first non-empty of `logs`, else of the screen output.
pub(crate) fn log_tail_of(dir: &Path, logs: &[&str]) -> String {
    let files: Vec<&str> = logs.iter().copied().chain([SCREEN]).collect();
    process::tail_of_files(dir, &files, TAIL)
}

/// One line of `checks.txt`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Check {
    pub(crate) step: u64,
    pub(crate) values: [f64; 3],
}

pub(crate) fn read_checks(path: &Path) -> Result<Vec<Check>> {
    let text = crate::io::read_text(path)?;
    let mut out = Vec::new();
    for (n, l) in text.lines().enumerate() {
        let l = l.trim();
        if l.is_empty() || l.starts_with('#') {
            continue;
        }
        let toks: Vec<&str> = l.split_whitespace().collect();
        let bad = |m: &str| Error::Parse {
            path: path.to_path_buf(),
            line: n + 1,
            message: m.to_string(),
        };
        if toks.len() != 4 {
            return Err(bad("expected: step ke_over_pe residual stress_change"));
        }
        let step: u64 = toks[0].parse().map_err(|_| bad("step is not a number"))?;
        let mut values = [0.0f64; 3];
        for c in 0..3 {
            values[c] = toks[c + 1]
                .parse()
                .map_err(|_| bad("criterion value is not a number"))?;
            // LAMMPS prints NaN as "nan" or "-nan"; a NaN criterion means the run blew up.
            // The deck writes 1e300 for "no value yet", so an infinity is an overflow too.
            if !values[c].is_finite() {
                return Err(bad("a criterion is NaN or infinite: the run blew up"));
            }
        }
        out.push(Check { step, values });
    }
    Ok(out)
}

/// The native detector's bookkeeping replayed over the checks the peer printed.
pub(crate) fn criteria(scene: &Scene, checks: &[Check], last_step: u64) -> (bool, Vec<Criterion>) {
    let st = &scene.stop;
    let thresholds = [st.ke_over_pe, st.residual, st.stress_change];
    let names = ["ke_over_pe", "residual", "stress_change"];
    let c0 = first_check(scene);
    let mut held: [Option<u64>; 3] = [None; 3];
    let mut last = [f64::NAN; 3];
    let mut all = false;
    for ch in checks
        .iter()
        .filter(|c| c.step >= c0 && c.step <= last_step)
    {
        last = ch.values;
        for c in 0..3 {
            if ch.values[c] < thresholds[c] {
                held[c].get_or_insert(ch.step);
            } else {
                held[c] = None;
            }
        }
        all = held.iter().all(|h| h.is_some());
    }
    let crit = (0..3)
        .map(|c| Criterion {
            name: names[c].into(),
            threshold: thresholds[c],
            value: if last[c] >= 1e299 {
                f64::INFINITY
            } else {
                last[c]
            },
            held: held[c].is_some(),
            held_since: held[c],
        })
        .collect();
    (all, crit)
}

/// Fill the stopping-rule fields of a peer state from the checks the peer printed (the
/// native detector's bookkeeping replayed).
pub(crate) fn apply_checks(scene: &Scene, checks: &[Check], st: &mut PeerState) {
    let (converged, crit) = criteria(scene, checks, st.steps);
    st.converged = converged;
    st.converged_by = crate::io::converged_by(&crit, converged, scene.protocol.max_steps);
    st.ke_over_pe = crit.first().map(|c| c.value).unwrap_or(f64::NAN);
    st.criteria = crit;
}

/// Contacts of the mobile particles with a flat bottom wall, rebuilt from the dumped
/// positions and velocities as the native force loop computes them (the dumps of LAMMPS
/// and LIGGGHTS list particle pairs only).
fn add_bottom_wall_contacts(
    scene: &Scene,
    init: &InitialState,
    arr: &dump::AtomArrays,
    contacts: &mut Vec<Contact>,
) {
    if let Some(zw) = init.walls.bottom {
        let law = crate::scene::build::contact_law(scene);
        for i in 0..init.len() {
            if init.info[i].fixed {
                continue;
            }
            if let Some(c) = crate::engines::bottom_wall_contact(
                i,
                arr.z[i],
                arr.vz[i],
                0.5 * arr.diameter[i],
                zw,
                &law,
            ) {
                contacts.push(c);
            }
        }
    }
}

/// With friction the bottom wall's force has a tangential part that the positions do not
/// give: a frictional deck dumps the wall fix's per-atom force (`f_base[2]`, `f_base[3]`,
/// flag `f_base[1]`), which replaces the rebuilt one.
fn wall_tangential(init: &InitialState, atoms: &Frame, contacts: &mut [Contact]) -> Result<()> {
    if init.walls.bottom.is_none() {
        return Ok(());
    }
    let cols = atoms.columns_of(&["id", "f_base[1]", "f_base[2]", "f_base[3]"])?;
    let mut wall = vec![None; init.len()];
    for (k, r) in atoms.rows.iter().enumerate() {
        let id = dump::as_index(r[cols[0]], atoms, k, "atom id")?;
        if r[cols[1]] != 0.0 && (1..=init.len()).contains(&id) {
            wall[id - 1] = Some((r[cols[2]], r[cols[3]]));
        }
    }
    for c in contacts
        .iter_mut()
        .filter(|c| c.j == crate::model::WALL_BOTTOM)
    {
        if let Some((fx, fz)) = wall[c.i] {
            c.fx = fx;
            c.fz = fz;
            c.fn_ = fz;
        }
    }
    Ok(())
}

/// Parse the final dumps into a peer state: the dialect's pair contacts, each pair once
/// (a pair listed twice is an error: `dump::check_unique_pairs`), the contact dump of the
/// atom dump's step, and the bottom wall contacts rebuilt from the positions.
pub(crate) fn parse_state<D: Dialect>(
    scene: &Scene,
    init: &InitialState,
    dir: &Path,
) -> Result<(PeerState, Frame)> {
    let atoms = dump::read_last_frame(&dir.join(ATOMS_DUMP), dump::DumpKind::Atoms)?;
    let arr = dump::atom_arrays(&atoms, init.len())?;
    D::check_atoms(init, &atoms, &arr)?;
    let cont = dump::read_last_frame(&dir.join(CONTACTS_DUMP), dump::DumpKind::Entries)?;
    dump::check_same_step(&atoms, &cont)?;
    let mut contacts = D::pair_contacts(init, &arr, &cont)?;
    contacts.sort_by_key(|c| (c.i, c.j));
    if let Some(w) = contacts
        .windows(2)
        .find(|w| (w[0].i, w[0].j) == (w[1].i, w[1].j))
    {
        return Err(Error::Data {
            path: cont.path.clone(),
            message: format!(
                "contact ({}, {}) is listed twice: duplicate contact",
                w[0].i + 1,
                w[0].j + 1
            ),
        });
    }
    if let Some(c) = contacts.iter().find(|c| {
        ![c.nx, c.nz, c.overlap, c.fn_, c.fx, c.fz]
            .iter()
            .all(|v| v.is_finite())
    }) {
        return Err(Error::Data {
            path: cont.path.clone(),
            message: format!("contact ({}, {}) has a non-finite value", c.i + 1, c.j + 1),
        });
    }
    add_bottom_wall_contacts(scene, init, &arr, &mut contacts);
    if let Some(f) = super::friction::of(scene) {
        wall_tangential(init, &atoms, &mut contacts)?;
        for c in contacts.iter_mut() {
            super::friction::set_tangential(c, f.mu);
        }
    }
    if let Some(c) = contacts
        .iter()
        .find(|c| !(c.fn_.is_finite() && c.overlap.is_finite()))
    {
        return Err(atoms.row_error(
            0,
            format!(
                "the bottom wall contact of atom {} is not finite (position or velocity out of range)",
                c.i + 1
            ),
        ));
    }
    let omega = spin(&atoms, init.len())?;
    let dump::AtomArrays {
        x,
        z,
        diameter,
        mass,
        ..
    } = arr;
    let st = PeerState {
        x,
        z,
        diameter,
        mass,
        contacts,
        steps: atoms.timestep,
        converged: false,
        converged_by: String::new(),
        criteria: Vec::new(),
        ke_over_pe: f64::NAN,
        wall_seconds: 0.0,
        engine_version: String::new(),
        notes: Vec::new(),
        omega,
    };
    Ok((st, atoms))
}

/// The spin per pilestress id from the atom dump's `omegaz` column (LAMMPS's frictional
/// decks dump it; the x–y plane there is pilestress's x–z, and the slip at the bottom wall
/// is v_x + r ω_z in both, so the sign carries over), or empty when the dump has none.
fn spin(atoms: &Frame, n: usize) -> Result<Vec<f64>> {
    let Ok(cols) = atoms.columns_of(&["id", "omegaz"]) else {
        return Ok(Vec::new());
    };
    let mut w = vec![0.0; n];
    for (k, r) in atoms.rows.iter().enumerate() {
        let id = dump::as_index(r[cols[0]], atoms, k, "atom id")?;
        let v = r[cols[1]];
        if !v.is_finite() {
            return Err(atoms.row_error(k, format!("atom {id}: omegaz is not finite")));
        }
        if (1..=n).contains(&id) {
            w[id - 1] = v;
        }
    }
    Ok(w)
}

/// The final state of a run from the files the deck wrote in `dir` (final dumps and
/// checks), with every check a run makes on them.
pub(crate) fn parse_dir<D: Dialect>(
    scene: &Scene,
    init: &InitialState,
    dir: &Path,
) -> Result<PeerState> {
    let (mut st, atoms) = parse_state::<D>(scene, init, dir)?;
    let checks = read_checks(&dir.join(CHECKS))?;
    apply_checks(scene, &checks, &mut st);
    D::finish(&mut st, &atoms, &PeerOptions::default())?;
    Ok(st)
}
