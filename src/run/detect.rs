//! Static detection of an MD run: the state is static when, at one check, (1) kinetic over
//! elastic energy, (2) the largest residual force on a mobile particle over its weight, and
//! (3) the largest change of a per-particle stress component since the previous check over
//! the largest stress component, are all below their thresholds, and have been since they
//! first were. KE alone can pass at the turning point of an oscillation; the force and
//! stress tests cannot. The elastic energy is the contact law's (normal springs, as the
//! peers' decks count it).
//!
//! A frictional scene counts the rotational kinetic energy ½ I ω² in KE, and its residual
//! is the larger of the force residual and the torque residual |τ_i| / (m_i g r_i), τ_i the
//! torque of the contacts (`observe::torque_sums`): a spinning or twisted disc is not static.

use crate::force::PileField;
use crate::io::Criterion;
use crate::model::Particles;
use crate::observe::{self, Contact};
use crate::scene::Scene;

/// Measures of one static check.
#[derive(Debug, Clone, Copy)]
pub struct Measures {
    pub ke_over_pe: f64,
    pub residual: f64,
    pub stress_change: f64,
}

pub struct Detector {
    thresholds: [f64; 3],
    held_since: [Option<u64>; 3],
    prev_sigma: Option<Vec<[f64; 3]>>,
    pub last: Option<Measures>,
}

impl Detector {
    pub fn new(scene: &Scene) -> Self {
        let s = &scene.stop;
        Detector {
            thresholds: [s.ke_over_pe, s.residual, s.stress_change],
            held_since: [None; 3],
            prev_sigma: None,
            last: None,
        }
    }

    pub fn reset(&mut self) {
        self.held_since = [None; 3];
        self.prev_sigma = None;
    }

    /// Evaluate the criteria at the current state; true when all three hold.
    pub fn check(
        &mut self,
        p: &Particles,
        field: &PileField,
        step: u64,
        contacts: &[Contact],
        g: f64,
    ) -> bool {
        let law = &field.law;
        let pe: f64 = contacts
            .iter()
            .map(|c| law.energy(c.overlap, observe::contact_reff(&p.radius, c)))
            .sum();
        let mut ke = p.kinetic_energy();
        let (fx, fz) = observe::contact_force_sums(p.len(), contacts);
        let mut residual: f64 = 0.0;
        for i in p.first_mobile..p.len() {
            let w = p.mass[i] * g;
            // Side-wall reactions are in the contact sums, so x-held particles balance in x.
            let rx = fx[i];
            let rz = fz[i] - w;
            residual = residual.max((rx * rx + rz * rz).sqrt() / w);
        }
        if let Some(f) = &field.friction {
            ke += f.spin.kinetic_energy(p);
            let tau = observe::torque_sums(&p.radius, contacts);
            let f = p.first_mobile;
            for (t, (m, r)) in tau[f..].iter().zip(p.mass[f..].iter().zip(&p.radius[f..])) {
                residual = residual.max(t.abs() / (m * g * r));
            }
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
                held.get_or_insert(step);
            } else {
                *held = None;
            }
        }
        self.held_since.iter().all(|h| h.is_some())
    }

    pub fn criteria(&self) -> Vec<Criterion> {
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
