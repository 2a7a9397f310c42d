//! The native engine's step loop: gravity ramp, optional polydisperse growth, static
//! detection, and the result in the common schema.
//!
//! Gravity follows g_n = g min(n/N, 1) at step n (step 0, the set-up force evaluation, has
//! g = 0), which is what the LAMMPS deck's `(step<N)*step/N+(step>=N)` gives.
//!
//! Static detection, checked every `static.check_every` steps once the ramp is over: the
//! state is static when, at one check, (1) kinetic over elastic energy, (2) the largest
//! residual force on a mobile particle over its weight, and (3) the largest change of a
//! per-particle stress component since the previous check over the largest stress
//! component, are all below their thresholds. KE alone can pass at the turning point of an
//! oscillation; the force and stress tests cannot.

use crate::error::{Error, Result};
use crate::force::{ForceField, PileField};
use crate::integrate::{self, Integrator};
use crate::io::{Criterion, ResultSet, RunEnd, Summary};
use crate::model::{ContactLaw, Particles};
use crate::observe::{self, Contact, ParticleRecord, Scale};
use crate::scene::build::{self, InitialState};
use crate::scene::Scene;
use std::io::IsTerminal;
use std::time::Instant;

#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Run even when dt exceeds the integrator's stability limit.
    pub allow_unstable: bool,
    /// Show a progress spinner on a terminal.
    pub progress: bool,
    /// Path of the scene file, recorded in the summary.
    pub scene_file: String,
    /// Instruction set of the pair kernel (None: the fastest this CPU has). Results are
    /// bit-identical either way; the choice exists to show that, and for benchmarks.
    pub isa: Option<crate::force::Isa>,
}

/// Largest overlap (in d0) before a run is declared blown up.
const BLOWUP_OVERLAP: f64 = 0.2;

/// A running pile: state, forces and integrator.
pub struct Pile {
    pub state: InitialState,
    pub p: Particles,
    pub field: PileField,
    pub integ: Box<dyn Integrator>,
    pub dt: f64,
    pub step: u64,
}

impl Pile {
    /// Set up a pile from its initial state; checks the time step.
    pub fn new(scene: &Scene, state: InitialState, allow_unstable: bool) -> Result<Pile> {
        let origin: &str = &scene.origin;
        let n = state.len();
        let first_mobile = state.n_fixed();
        debug_assert!(state.info[..first_mobile].iter().all(|p| p.fixed));
        let mut p = Particles {
            x: state.x.clone(),
            z: state.z.clone(),
            vx: vec![0.0; n],
            vz: vec![0.0; n],
            fx: vec![0.0; n],
            fz: vec![0.0; n],
            radius: state.diameter.iter().map(|d| 0.5 * d).collect(),
            mass: state.mass.clone(),
            inv_mx: vec![0.0; n],
            inv_mz: vec![0.0; n],
            first_mobile,
        };
        set_inverse_masses(&mut p, &state);
        let mat = &scene.material;
        let law = ContactLaw {
            k: mat.k(),
            mu: mat.mu(),
            clip: mat.clip_attractive,
        };
        let dt = scene.protocol.dt;
        let kind = scene.protocol.integrator;
        let mut m_min = p.mass[first_mobile..]
            .iter()
            .cloned()
            .fold(f64::INFINITY, f64::min);
        if let Some(t) = &state.target_diameter {
            for (i, d) in t.iter().enumerate().skip(first_mobile) {
                m_min = m_min.min(build::mass_of(*d, mat.d0, mat.mass).min(p.mass[i]));
            }
        }
        let (limit, omega) = integrate::dt_limit(kind, law.k, law.mu, m_min);
        if dt > limit && !allow_unstable {
            return Err(Error::UnstableDt {
                path: origin.to_string(),
                dt,
                limit,
                omega,
                integrator: kind.name().into(),
            });
        }
        let mut field = PileField::new(law, state.walls, scene.neighbor.skin * mat.d0);
        field.g = 0.0;
        field.compute_forces(&mut p);
        let mut integ = integrate::make(kind, n);
        integ.init(&p, dt);
        Ok(Pile {
            state,
            p,
            field,
            integ,
            dt,
            step: 0,
        })
    }

    /// Bytes held by the hot arrays, the integrator-independent part of the memory.
    pub fn memory_bytes(&self) -> usize {
        let p = &self.p;
        8 * (p.x.capacity()
            + p.z.capacity()
            + p.vx.capacity()
            + p.vz.capacity()
            + p.fx.capacity()
            + p.fz.capacity()
            + p.radius.capacity()
            + p.mass.capacity()
            + p.inv_mx.capacity()
            + p.inv_mz.capacity())
            + self.field.neighbors.memory_bytes()
            + self.field.pairs.memory_bytes()
    }

    /// One step at gravity `g`.
    #[inline]
    pub fn advance(&mut self, g: f64) {
        self.step += 1;
        self.field.g = g;
        self.integ.step(&mut self.p, &mut self.field, self.dt);
    }

    /// Contacts of the current state (positive overlap), side-wall reactions included.
    pub fn contacts(&self) -> Vec<Contact> {
        observe::contacts(
            &self.p,
            &self.field.neighbors,
            &self.field.law,
            &self.state.walls,
            &self.state.info,
        )
    }

    /// Particle records of the current state with their contact-force sums.
    pub fn records(&self, contacts: &[Contact]) -> Vec<ParticleRecord> {
        let (fx, fz) = observe::contact_force_sums(self.p.len(), contacts);
        self.state
            .info
            .iter()
            .enumerate()
            .map(|(i, inf)| ParticleRecord {
                id: inf.id,
                row: inf.row,
                index: inf.index,
                x: self.p.x[i],
                z: self.p.z[i],
                d: 2.0 * self.p.radius[i],
                mass: self.p.mass[i],
                fixed: inf.fixed,
                x_fixed: inf.x_fixed,
                fx: fx[i],
                fz: fz[i],
            })
            .collect()
    }

    /// What a collapse says about its cause: the largest overlap and where, against the
    /// overlap the weight of the pile's height makes (H m g / k), and the base's part in it.
    fn collapse_cause(&self, contacts: &[Contact]) -> String {
        let d0 = self.state.geometry.d0;
        let m0 = self.state.geometry.m0;
        let rows = self.state.info.iter().map(|p| p.row).max().unwrap_or(0) + 1;
        let (g, k) = (self.field.g, self.field.law.k);
        let column = rows as f64 * m0 * g / k / d0;
        let worst = contacts
            .iter()
            .max_by(|a, b| a.overlap.total_cmp(&b.overlap))
            .map(|c| {
                let (x, z) = (self.p.x[c.i], self.p.z[c.i]);
                format!(
                    "The largest overlap is {:.3e} d0, between particle {} (row {}, x = {x:.4e} m, z = {z:.4e} m) and {}. ",
                    c.overlap / d0,
                    c.i,
                    self.state.info[c.i].row,
                    if c.j >= 0 { format!("particle {}", c.j) } else { "the bottom wall".into() }
                )
            })
            .unwrap_or_default();
        let bumpy = self.state.geometry.lowest_mobile_row > 0;
        let base = if bumpy {
            "On this bumpy base the lowest mobile row rests in the hollows of the immobile row: when the overlaps reach a few percent of d0 the edge particles are squeezed through between the base particles"
        } else {
            "On this flat base the side walls hold the two end particles of row 0 against the horizontal thrust: when the overlaps reach a few percent of d0 the end particles are squeezed out upwards"
        };
        format!(
            "{worst}The weight of the pile's {rows} rows compresses a contact near the base by about H m g / k = {column:.3e} d0 at g = {g:.4} m/s^2. {base}: g/k is too large for a pile of this height (lower protocol.g, or raise material.k_over_m). If the time step is the cause instead, a smaller protocol.dt removes it."
        )
    }

    /// Blow-up diagnosis: non-finite numbers or an overlap beyond BLOWUP_OVERLAP·d0.
    fn check_sane(&self, contacts: &[Contact]) -> Result<()> {
        for i in 0..self.p.len() {
            if !(self.p.x[i].is_finite()
                && self.p.z[i].is_finite()
                && self.p.vx[i].is_finite()
                && self.p.vz[i].is_finite())
            {
                return Err(Error::BlowUp {
                    step: self.step,
                    particle: i,
                    what: "has a non-finite position or velocity".into(),
                });
            }
        }
        let d0 = self.state.geometry.d0;
        let (x0, x1) = self
            .state
            .x
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        let z1 = self
            .state
            .z
            .iter()
            .cloned()
            .fold(f64::NEG_INFINITY, f64::max);
        let margin = 5.0 * d0;
        for i in self.p.first_mobile..self.p.len() {
            let (x, z) = (self.p.x[i], self.p.z[i]);
            if x < x0 - margin || x > x1 + margin || z > z1 + margin || z < -margin {
                let whither = if z < -margin {
                    "fell below the base"
                } else if z > z1 + margin {
                    "was thrown above the pile"
                } else {
                    "left the pile sideways"
                };
                return Err(Error::BlowUp {
                    step: self.step,
                    particle: i,
                    what: format!(
                        "(row {} at the start) {whither}: x = {x:.4e} m, z = {z:.4e} m, while the start spans x in [{x0:.4e}, {x1:.4e}] m, z up to {z1:.4e} m. {}",
                        self.state.info[i].row,
                        self.collapse_cause(contacts)
                    ),
                });
            }
        }
        if let Some(c) = contacts
            .iter()
            .max_by(|a, b| a.overlap.total_cmp(&b.overlap))
        {
            if c.overlap > BLOWUP_OVERLAP * d0 {
                return Err(Error::BlowUp {
                    step: self.step,
                    particle: c.i,
                    what: format!(
                        "overlaps {} by {:.3e} d0 (limit {BLOWUP_OVERLAP} d0). {}",
                        if c.j >= 0 {
                            format!("particle {}", c.j)
                        } else {
                            "a wall".into()
                        },
                        c.overlap / d0,
                        self.collapse_cause(contacts)
                    ),
                });
            }
        }
        Ok(())
    }
}

fn set_inverse_masses(p: &mut Particles, state: &InitialState) {
    for (i, inf) in state.info.iter().enumerate() {
        if inf.fixed {
            p.inv_mx[i] = 0.0;
            p.inv_mz[i] = 0.0;
        } else {
            p.inv_mz[i] = 1.0 / p.mass[i];
            p.inv_mx[i] = if inf.x_fixed { 0.0 } else { 1.0 / p.mass[i] };
        }
    }
}

/// Measures of one static check.
#[derive(Debug, Clone, Copy)]
struct Measures {
    ke_over_pe: f64,
    residual: f64,
    stress_change: f64,
}

struct Detector {
    thresholds: [f64; 3],
    held_since: [Option<u64>; 3],
    prev_sigma: Option<Vec<[f64; 3]>>,
    last: Option<Measures>,
}

impl Detector {
    fn new(scene: &Scene) -> Self {
        let s = &scene.stop;
        Detector {
            thresholds: [s.ke_over_pe, s.residual, s.stress_change],
            held_since: [None; 3],
            prev_sigma: None,
            last: None,
        }
    }

    fn reset(&mut self) {
        self.held_since = [None; 3];
        self.prev_sigma = None;
    }

    /// Evaluate the criteria at the current state; true when all three hold.
    fn check(&mut self, pile: &Pile, contacts: &[Contact], g: f64) -> bool {
        let p = &pile.p;
        let k = pile.field.law.k;
        let pe: f64 = contacts
            .iter()
            .map(|c| 0.5 * k * c.overlap * c.overlap)
            .sum();
        let ke = p.kinetic_energy();
        let (fx, fz) = observe::contact_force_sums(p.len(), contacts);
        let mut residual: f64 = 0.0;
        for i in p.first_mobile..p.len() {
            let w = p.mass[i] * g;
            // Side-wall reactions are in the contact sums, so x-held particles balance in x.
            let rx = fx[i];
            let rz = fz[i] - w;
            residual = residual.max((rx * rx + rz * rz).sqrt() / w);
        }
        let d: Vec<f64> = p.radius.iter().map(|r| 2.0 * r).collect();
        let sig = observe::sigma(&d, contacts);
        let scale = sig
            .iter()
            .flat_map(|s| s.iter())
            .map(|v| v.abs())
            .fold(0.0, f64::max);
        let change = match &self.prev_sigma {
            Some(prev) if prev.len() == sig.len() && scale > 0.0 => {
                sig.iter()
                    .zip(prev)
                    .flat_map(|(a, b)| (0..3).map(move |c| (a[c] - b[c]).abs()))
                    .fold(0.0, f64::max)
                    / scale
            }
            _ => f64::INFINITY,
        };
        self.prev_sigma = Some(sig);
        let m = Measures {
            ke_over_pe: if pe > 0.0 { ke / pe } else { f64::INFINITY },
            residual,
            stress_change: change,
        };
        self.last = Some(m);
        let values = [m.ke_over_pe, m.residual, m.stress_change];
        for ((value, threshold), held) in values
            .iter()
            .zip(self.thresholds)
            .zip(self.held_since.iter_mut())
        {
            if *value < threshold {
                held.get_or_insert(pile.step);
            } else {
                *held = None;
            }
        }
        self.held_since.iter().all(|h| h.is_some())
    }

    fn criteria(&self) -> Vec<Criterion> {
        let names = ["ke_over_pe", "residual", "stress_change"];
        let m = self.last.unwrap_or(Measures {
            ke_over_pe: f64::NAN,
            residual: f64::NAN,
            stress_change: f64::NAN,
        });
        let values = [m.ke_over_pe, m.residual, m.stress_change];
        (0..3)
            .map(|c| Criterion {
                name: names[c].into(),
                threshold: self.thresholds[c],
                value: values[c],
                held: self.held_since[c].is_some(),
                held_since: self.held_since[c],
            })
            .collect()
    }
}

/// Run a scene with the native engine to its static state.
pub fn run(scene: &Scene, opts: &RunOptions) -> Result<ResultSet> {
    if scene.protocol.method == crate::scene::Method::Static {
        return crate::static_solver::run(scene, opts);
    }
    let t0 = Instant::now();
    let state = build::initial_state(scene)?;
    let mut pile = Pile::new(scene, state, opts.allow_unstable)?;
    if let Some(isa) = opts.isa {
        if !pile.field.pairs.set_isa(isa) {
            return Err(Error::Other(format!(
                "--isa {}: this CPU cannot run it (available: {})",
                isa.name(),
                crate::force::Isa::available()
                    .iter()
                    .map(|i| i.name())
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
    }
    let pr = &scene.protocol;
    let every = scene.stop.check_every;
    let bar = progress_bar(opts.progress);
    let mut det = Detector::new(scene);
    let mut notes = Vec::new();

    // Phase 1: ramp gravity and relax.
    let mut converged = settle(
        &mut pile,
        &mut det,
        pr.g,
        pr.ramp_steps,
        pr.max_steps,
        every,
        &bar,
    )?;
    // Phase 2 (polydisperse scenes): grow the diameters from the relaxed pile, relax again.
    if let (Some(poly), Some(target)) = (
        &scene.pile.polydispersity,
        pile.state.target_diameter.clone(),
    ) {
        if converged {
            notes.push(format!(
                "monodisperse pile static at step {}; diameters grown over {} steps",
                pile.step, poly.ramp_steps
            ));
            let d0 = scene.material.d0;
            let m0 = scene.material.mass;
            let start = pile.step;
            for s in 1..=poly.ramp_steps {
                let frac = s as f64 / poly.ramp_steps as f64;
                for (i, t) in target.iter().enumerate().skip(pile.p.first_mobile) {
                    let d = d0 + (t - d0) * frac;
                    pile.p.radius[i] = 0.5 * d;
                    pile.p.mass[i] = build::mass_of(d, d0, m0);
                }
                for i in pile.p.first_mobile..pile.p.len() {
                    pile.p.inv_mz[i] = 1.0 / pile.p.mass[i];
                    pile.p.inv_mx[i] = if pile.state.info[i].x_fixed {
                        0.0
                    } else {
                        1.0 / pile.p.mass[i]
                    };
                }
                pile.integ.masses_changed(&pile.p);
                pile.advance(pr.g);
                if s.is_multiple_of(every) {
                    let c = pile.contacts();
                    pile.check_sane(&c)?;
                }
            }
            det.reset();
            let end_ramp = pile.step - start;
            let _ = end_ramp;
            converged = settle(&mut pile, &mut det, pr.g, 0, pr.max_steps, every, &bar)?;
        }
    }
    bar.finish_and_clear();

    let contacts = pile.contacts();
    let records = pile.records(&contacts);
    let mass: f64 = records.iter().filter(|r| !r.fixed).map(|r| r.mass).sum();
    let geo = pile.state.geometry;
    let scale = Scale {
        l: geo.l,
        x_left: geo.x_left,
        mass,
        g: pr.g,
    };
    let stress = observe::stress_records(&records, &contacts, &scale);
    let inv = observe::invariants(&records, &contacts, pr.g);
    let criteria = det.criteria();
    let converged_by = crate::io::converged_by(&criteria, converged, pr.max_steps);
    let ke_over_pe = criteria[0].value;
    let summary = Summary {
        neighbor_builds: pile.field.neighbors.builds,
        force_evaluations: pile.field.evaluations,
        ..Summary::of_run(
            scene,
            &opts.scene_file,
            &geo,
            &records,
            &contacts,
            inv,
            RunEnd::native(
                pile.step,
                converged,
                converged_by,
                criteria,
                ke_over_pe,
                t0.elapsed().as_secs_f64(),
                notes,
            ),
        )
    };
    Ok(ResultSet {
        particles: records,
        contacts,
        stress,
        summary,
        scene_toml: scene.to_toml(),
    })
}

/// Ramp gravity over `ramp` steps from the current step, then step until static or until
/// the global step count reaches `max_steps`. Returns whether the state is static.
fn settle(
    pile: &mut Pile,
    det: &mut Detector,
    g: f64,
    ramp: u64,
    max_steps: u64,
    every: u64,
    bar: &indicatif::ProgressBar,
) -> Result<bool> {
    let start = pile.step;
    while pile.step < max_steps {
        let n = pile.step + 1 - start;
        let gn = if n >= ramp {
            g
        } else {
            g * n as f64 / ramp as f64
        };
        pile.advance(gn);
        if pile.step.is_multiple_of(every) {
            let contacts = pile.contacts();
            pile.check_sane(&contacts)?;
            if n >= ramp && det.check(pile, &contacts, g) {
                return Ok(true);
            }
            if let Some(m) = det.last {
                bar.set_message(format!(
                    "step {}  KE/PE {:.2e}  residual {:.2e}  dσ {:.2e}",
                    pile.step, m.ke_over_pe, m.residual, m.stress_change
                ));
            } else {
                bar.set_message(format!("step {}  ramping gravity", pile.step));
            }
            bar.tick();
        }
    }
    Ok(false)
}

fn progress_bar(enabled: bool) -> indicatif::ProgressBar {
    if enabled && std::io::stderr().is_terminal() {
        let b = indicatif::ProgressBar::new_spinner();
        b.set_style(
            indicatif::ProgressStyle::with_template("{spinner} [{elapsed_precise}] {msg}")
                .expect("static template"),
        );
        b
    } else {
        indicatif::ProgressBar::hidden()
    }
}
