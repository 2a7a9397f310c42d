//! Coarse-grained continuum fields of a static state (Goldhirsch, Granular Matter 12, 2010;
//! Weinhart, Thornton, Luding, Bokhove, Granular Matter 14, 2012), from any engine's result.
//!
//! - Density (kg/m²): ρ(r) = Σ_i m_i ψ(r − r_i), every particle (fixed ones included).
//! - Contact stress (N/m, compression positive like `stress.csv`):
//!   σ(r) = −Σ_c sym(f_c ⊗ l_c) ∫_0^1 ψ(r − r_i − s l_c) ds, f_c the force on i, l_c the
//!   branch vector r_j − r_i for a pair and, for a wall contact, the vector from the centre
//!   to the contact point (r_i − δ/2) n_c, the point `observe::invariants` uses. The kernel
//!   is spread along the branch, so that ∫σ dA = −Σ_c l_c ⊗ f_c = Σ_i σ_i V_i exactly and
//!   ∂_x σ_xz + ∂_z σ_zz + ρ g = 0 wherever only force-balanced particles are within the
//!   kernel's reach (mass and momentum balance of the coarse-grained fields are exact).
//! - Kernels, normalised over the plane (∫ψ dA = 1), W the width given in units of d0:
//!   Lucy (the default, as MercuryCG): ψ(r) = 5/(π c²) (1 + 3r/c)(1 − r/c)³ for r < c, with
//!   cut-off radius c = W (as MercuryCG's `-w`); its second moment is ∫ r² ψ dA = 5c²/28,
//!   i.e. a standard deviation of c √(5/56) = 0.30 c per Cartesian direction.
//!   Gauss: ψ(r) = exp(−r²/(2W²)) / (2π W² (1 − e^{−9/2})) for r < 3W, standard deviation
//!   W per direction, cut off at 3W and normalised as the truncated kernel (the factor
//!   1 − e^{−9/2} = 0.98889 is the mass of the untruncated Gaussian inside 3W), so that
//!   both kernels conserve the integral.
//! - The line integral over s is split where the branch enters and leaves the kernel's
//!   support and at the point closest to r (where the Lucy kernel's r³ term is not smooth),
//!   and each piece is integrated by `GL_POINTS`-point Gauss–Legendre. Against the exact
//!   integral of the Lucy kernel along a line (closed form, `tests` below) the largest
//!   error is 8e-10 of the kernel's peak value ψ(0) (16 points; 8 gave 2.5e-7).
//!
//! The grid covers the bounding box of the discs plus the kernel's cut-off radius on every
//! side (c = W for Lucy, 3W for Gauss), so that no kernel mass falls off the grid and
//! Σ σ(r) H² approximates ∫ σ dA with the quadrature error of a normalised kernel only.

use super::{principal, Contact};
use crate::io::ResultSet;
use std::fmt::Write;

/// Gauss–Legendre points per piece of a branch (at most two pieces per branch and point).
pub const GL_POINTS: usize = 16;

/// The smoothing function.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Kernel {
    /// Lucy's polynomial, cut-off radius c = W.
    Lucy,
    /// Gaussian of standard deviation W, cut off at 3W, renormalised.
    Gauss,
}

impl Kernel {
    pub fn name(self) -> &'static str {
        match self {
            Kernel::Lucy => "lucy",
            Kernel::Gauss => "gauss",
        }
    }
}

/// `pilestress fields` options, lengths in units of d0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldOptions {
    pub kernel: Kernel,
    /// W: Lucy's cut-off radius, or the Gaussian's standard deviation (d0).
    pub width: f64,
    /// H: grid spacing (d0).
    pub spacing: f64,
}

impl Default for FieldOptions {
    fn default() -> Self {
        FieldOptions {
            kernel: Kernel::Lucy,
            width: 1.0,
            spacing: 0.25,
        }
    }
}

/// A kernel of a given width in metres.
#[derive(Debug, Clone, Copy)]
pub struct Smoothing {
    pub kernel: Kernel,
    /// W in metres.
    pub w: f64,
    /// Cut-off radius (m): W for Lucy, 3W for Gauss.
    pub cutoff: f64,
    norm: f64,
}

impl Smoothing {
    pub fn new(kernel: Kernel, w: f64) -> Smoothing {
        let pi = std::f64::consts::PI;
        match kernel {
            Kernel::Lucy => Smoothing {
                kernel,
                w,
                cutoff: w,
                norm: 5.0 / (pi * w * w),
            },
            Kernel::Gauss => Smoothing {
                kernel,
                w,
                cutoff: 3.0 * w,
                norm: 1.0 / (2.0 * pi * w * w * (1.0 - (-4.5f64).exp())),
            },
        }
    }

    /// ψ at squared distance r2 (m⁻²).
    #[inline]
    pub fn psi2(&self, r2: f64) -> f64 {
        if r2 >= self.cutoff * self.cutoff {
            return 0.0;
        }
        match self.kernel {
            Kernel::Lucy => {
                let q = r2.sqrt() / self.w;
                let a = 1.0 - q;
                self.norm * (1.0 + 3.0 * q) * a * a * a
            }
            Kernel::Gauss => self.norm * (-0.5 * r2 / (self.w * self.w)).exp(),
        }
    }

    /// ∫_0^1 ψ(p − a − s l) ds for the segment from a along l, evaluated at p.
    pub fn line(&self, p: (f64, f64), a: (f64, f64), l: (f64, f64), gl: &Gl) -> f64 {
        let (dx, dz) = (p.0 - a.0, p.1 - a.1);
        let (lx, lz) = l;
        let l2 = lx * lx + lz * lz;
        if l2 == 0.0 {
            return self.psi2(dx * dx + dz * dz);
        }
        let c2 = self.cutoff * self.cutoff;
        let proj = dx * lx + dz * lz;
        let s_star = proj / l2;
        let b2 = (dx * dx + dz * dz - proj * s_star).max(0.0);
        if b2 >= c2 {
            return 0.0;
        }
        let half = ((c2 - b2) / l2).sqrt();
        let (lo, hi) = ((s_star - half).max(0.0), (s_star + half).min(1.0));
        if lo >= hi {
            return 0.0;
        }
        // ψ along the branch depends on the distance only: b² + l² (s − s*)².
        let f = |s: f64| self.psi2(b2 + l2 * (s - s_star) * (s - s_star));
        if s_star > lo && s_star < hi {
            gl.integrate(&f, lo, s_star) + gl.integrate(&f, s_star, hi)
        } else {
            gl.integrate(&f, lo, hi)
        }
    }
}

/// Gauss–Legendre nodes and weights on [−1, 1].
#[derive(Debug, Clone)]
pub struct Gl {
    x: Vec<f64>,
    w: Vec<f64>,
}

impl Gl {
    pub fn new(n: usize) -> Gl {
        let mut x = vec![0.0; n];
        let mut w = vec![0.0; n];
        for i in 0..n {
            // Newton on P_n from Chebyshev's guess.
            let mut t = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
            let mut dp = 1.0;
            for _ in 0..100 {
                let (mut p0, mut p1) = (1.0, t);
                for k in 2..=n {
                    let p2 = ((2 * k - 1) as f64 * t * p1 - (k - 1) as f64 * p0) / k as f64;
                    p0 = p1;
                    p1 = p2;
                }
                let pn = if n == 0 { 1.0 } else { p1 };
                let pm = if n == 1 { 1.0 } else { p0 };
                dp = n as f64 * (t * pn - pm) / (t * t - 1.0);
                let dt = pn / dp;
                t -= dt;
                if dt.abs() < 1e-16 {
                    break;
                }
            }
            x[i] = t;
            w[i] = 2.0 / ((1.0 - t * t) * dp * dp);
        }
        Gl { x, w }
    }

    pub fn integrate(&self, f: &dyn Fn(f64) -> f64, a: f64, b: f64) -> f64 {
        let (m, h) = (0.5 * (a + b), 0.5 * (b - a));
        h * self
            .x
            .iter()
            .zip(&self.w)
            .map(|(x, w)| w * f(m + h * x))
            .sum::<f64>()
    }
}

/// One branch: start, vector, and −sym(f ⊗ l) as (xx, zz, xz).
#[derive(Debug, Clone, Copy)]
struct Branch {
    ax: f64,
    az: f64,
    lx: f64,
    lz: f64,
    t: [f64; 3],
}

/// The branch vectors and stress weights of a result's contacts, and its masses, binned so
/// that a point sees only what lies within the kernel's reach.
pub struct CoarseGrainer {
    pub smoothing: Smoothing,
    branches: Vec<Branch>,
    masses: Vec<(f64, f64, f64)>,
    gl: Gl,
    cell: f64,
    x0: f64,
    z0: f64,
    nx: usize,
    nz: usize,
    branch_bins: Vec<Vec<u32>>,
    mass_bins: Vec<Vec<u32>>,
}

/// Field values at one point: ρ (kg/m²) and σ (xx, zz, xz; N/m, compression positive).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FieldValue {
    pub rho: f64,
    pub s: [f64; 3],
}

/// The branch vector of a contact, as in `observe::invariants`.
pub fn branch(r: &ResultSet, c: &Contact) -> (f64, f64) {
    let pi = &r.particles[c.i];
    if c.j >= 0 {
        let pj = &r.particles[c.j as usize];
        (pj.x - pi.x, pj.z - pi.z)
    } else {
        let q = 0.5 * pi.d - 0.5 * c.overlap;
        (q * c.nx, q * c.nz)
    }
}

impl CoarseGrainer {
    pub fn new(r: &ResultSet, kernel: Kernel, w: f64) -> CoarseGrainer {
        let smoothing = Smoothing::new(kernel, w);
        let branches: Vec<Branch> = r
            .contacts
            .iter()
            .map(|c| {
                let p = &r.particles[c.i];
                let (lx, lz) = branch(r, c);
                let xz = 0.5 * (c.fx * lz + c.fz * lx);
                Branch {
                    ax: p.x,
                    az: p.z,
                    lx,
                    lz,
                    t: [-c.fx * lx, -c.fz * lz, -xz],
                }
            })
            .collect();
        let masses: Vec<(f64, f64, f64)> = r.particles.iter().map(|p| (p.x, p.z, p.mass)).collect();
        let cut = smoothing.cutoff;
        let mut lo = (f64::INFINITY, f64::INFINITY);
        let mut hi = (f64::NEG_INFINITY, f64::NEG_INFINITY);
        for p in &r.particles {
            lo = (lo.0.min(p.x - p.d), lo.1.min(p.z - p.d));
            hi = (hi.0.max(p.x + p.d), hi.1.max(p.z + p.d));
        }
        if !lo.0.is_finite() {
            lo = (0.0, 0.0);
            hi = (0.0, 0.0);
        }
        let (x0, z0) = (lo.0 - cut, lo.1 - cut);
        let (ex, ez) = (hi.0 + cut - x0, hi.1 + cut - z0);
        // Bins of the cut-off radius, at most 4096 per direction.
        let cell = cut.max(ex / 4096.0).max(ez / 4096.0).max(f64::MIN_POSITIVE);
        let nx = (ex / cell).ceil() as usize + 1;
        let nz = (ez / cell).ceil() as usize + 1;
        let mut cg = CoarseGrainer {
            smoothing,
            branches,
            masses,
            gl: Gl::new(GL_POINTS),
            cell,
            x0,
            z0,
            nx,
            nz,
            branch_bins: vec![Vec::new(); nx * nz],
            mass_bins: vec![Vec::new(); nx * nz],
        };
        for (k, b) in cg.branches.clone().iter().enumerate() {
            let (bx0, bx1) = (b.ax.min(b.ax + b.lx) - cut, b.ax.max(b.ax + b.lx) + cut);
            let (bz0, bz1) = (b.az.min(b.az + b.lz) - cut, b.az.max(b.az + b.lz) + cut);
            let (i0, i1) = (cg.bin_x(bx0), cg.bin_x(bx1));
            let (j0, j1) = (cg.bin_z(bz0), cg.bin_z(bz1));
            for j in j0..=j1 {
                for i in i0..=i1 {
                    cg.branch_bins[j * nx + i].push(k as u32);
                }
            }
        }
        for (k, &(x, z, _)) in cg.masses.clone().iter().enumerate() {
            let (i0, i1) = (cg.bin_x(x - cut), cg.bin_x(x + cut));
            let (j0, j1) = (cg.bin_z(z - cut), cg.bin_z(z + cut));
            for j in j0..=j1 {
                for i in i0..=i1 {
                    cg.mass_bins[j * nx + i].push(k as u32);
                }
            }
        }
        cg
    }

    fn bin_x(&self, x: f64) -> usize {
        (((x - self.x0) / self.cell).floor().max(0.0) as usize).min(self.nx - 1)
    }

    fn bin_z(&self, z: f64) -> usize {
        (((z - self.z0) / self.cell).floor().max(0.0) as usize).min(self.nz - 1)
    }

    /// ρ and σ at (x, z).
    pub fn at(&self, x: f64, z: f64) -> FieldValue {
        let fx = (x - self.x0) / self.cell;
        let fz = (z - self.z0) / self.cell;
        if fx < 0.0 || fz < 0.0 || fx >= self.nx as f64 || fz >= self.nz as f64 {
            return FieldValue::default();
        }
        let bin = fz as usize * self.nx + fx as usize;
        let mut v = FieldValue::default();
        let sm = &self.smoothing;
        for &k in &self.mass_bins[bin] {
            let (mx, mz, m) = self.masses[k as usize];
            v.rho += m * sm.psi2((x - mx) * (x - mx) + (z - mz) * (z - mz));
        }
        for &k in &self.branch_bins[bin] {
            let b = &self.branches[k as usize];
            let w = sm.line((x, z), (b.ax, b.az), (b.lx, b.lz), &self.gl);
            if w != 0.0 {
                for (s, t) in v.s.iter_mut().zip(&b.t) {
                    *s += w * t;
                }
            }
        }
        v
    }
}

/// A regular grid: points (x0 + i h, z0 + j h), i < nx, j < nz; x runs fastest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    pub x0: f64,
    pub z0: f64,
    pub h: f64,
    pub nx: usize,
    pub nz: usize,
}

/// Grids beyond this many points are refused (memory and time; a 1717-particle pile at the
/// default spacing needs about 3e4).
pub const MAX_GRID_POINTS: usize = 20_000_000;

impl Grid {
    /// The grid of spacing h (m) covering the discs of every result plus `margin` (m) on each
    /// side; its lines sit on multiples of h, so that two results of the same pile share it.
    pub fn covering(results: &[&ResultSet], h: f64, margin: f64) -> Grid {
        let mut lo = (f64::INFINITY, f64::INFINITY);
        let mut hi = (f64::NEG_INFINITY, f64::NEG_INFINITY);
        for r in results {
            for p in &r.particles {
                lo = (lo.0.min(p.x - 0.5 * p.d), lo.1.min(p.z - 0.5 * p.d));
                hi = (hi.0.max(p.x + 0.5 * p.d), hi.1.max(p.z + 0.5 * p.d));
            }
        }
        if !lo.0.is_finite() {
            return Grid {
                x0: 0.0,
                z0: 0.0,
                h,
                nx: 1,
                nz: 1,
            };
        }
        let i0 = ((lo.0 - margin) / h).floor();
        let j0 = ((lo.1 - margin) / h).floor();
        let i1 = ((hi.0 + margin) / h).ceil();
        let j1 = ((hi.1 + margin) / h).ceil();
        // A spacing of zero, or a result with absurd coordinates, asks for a grid without
        // end: its sides are clamped so that `on_grid` refuses it as too large (a NaN or
        // negative span is one point), never wrapping around to an empty grid.
        const SIDE: f64 = (1u64 << 24) as f64;
        let side = |n: f64| {
            if n.is_finite() {
                n.clamp(0.0, SIDE) as usize + 1
            } else {
                SIDE as usize + 1
            }
        };
        Grid {
            x0: i0 * h,
            z0: j0 * h,
            h,
            nx: side(i1 - i0),
            nz: side(j1 - j0),
        }
    }

    pub fn len(&self) -> usize {
        self.nx.saturating_mul(self.nz)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn x(&self, i: usize) -> f64 {
        self.x0 + i as f64 * self.h
    }

    pub fn z(&self, j: usize) -> f64 {
        self.z0 + j as f64 * self.h
    }
}

/// Fields on a grid.
#[derive(Debug, Clone)]
pub struct FieldMap {
    pub options: FieldOptions,
    pub grid: Grid,
    /// Index j * nx + i.
    pub values: Vec<FieldValue>,
    /// Cut-off radius of the kernel (m).
    pub cutoff: f64,
}

impl FieldMap {
    pub fn get(&self, i: usize, j: usize) -> &FieldValue {
        &self.values[j * self.grid.nx + i]
    }

    /// Σ σ(r) H² over the grid (xx, zz, xz).
    pub fn integral(&self) -> [f64; 3] {
        let h2 = self.grid.h * self.grid.h;
        let mut s = [0.0; 3];
        for v in &self.values {
            for (a, b) in s.iter_mut().zip(&v.s) {
                *a += b * h2;
            }
        }
        s
    }

    /// `fields.csv`: x, z (m), rho (kg/m²), sxx, szz, sxz (N/m, compression positive),
    /// smax, smin (N/m), phi (degrees); principal values and phi are empty where σ = 0.
    pub fn csv(&self) -> String {
        let mut o = String::from("x,z,rho,sxx,szz,sxz,smax,smin,phi\n");
        for j in 0..self.grid.nz {
            for i in 0..self.grid.nx {
                let v = self.get(i, j);
                let _ = write!(
                    o,
                    "{},{},{},{},{},{},",
                    self.grid.x(i),
                    self.grid.z(j),
                    v.rho,
                    v.s[0],
                    v.s[1],
                    v.s[2]
                );
                if v.s.iter().any(|s| *s != 0.0) {
                    let (a, b, phi) = principal(v.s[0], v.s[1], v.s[2]);
                    let _ = writeln!(o, "{a},{b},{phi}");
                } else {
                    o.push_str(",,\n");
                }
            }
        }
        o
    }
}

/// Σ_i σ_i V_i (xx, zz, xz) of a result: the integral the field must reproduce.
pub fn particle_integral(r: &ResultSet) -> [f64; 3] {
    let mut s = [0.0; 3];
    for (st, p) in r.stress.iter().zip(&r.particles) {
        let v = super::cell_area(p.d);
        s[0] += st.sxx * v;
        s[1] += st.szz * v;
        s[2] += st.sxz * v;
    }
    s
}

/// The fields of `r` on its own grid (lengths of `o` in units of the result's d0).
pub fn compute(r: &ResultSet, o: &FieldOptions) -> crate::Result<FieldMap> {
    let d0 = r.summary.d0;
    let cg = CoarseGrainer::new(r, o.kernel, o.width * d0);
    let grid = Grid::covering(&[r], o.spacing * d0, cg.smoothing.cutoff);
    on_grid(&cg, grid, o)
}

/// Check W and H: positive, finite, and a grid of bounded size.
pub fn check_options(o: &FieldOptions) -> crate::Result<()> {
    for (name, v) in [("--width", o.width), ("--spacing", o.spacing)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(crate::Error::Other(format!(
                "{name} must be a finite number > 0 (units of d0), got {v}"
            )));
        }
    }
    Ok(())
}

/// The fields of a coarse-grainer on a given grid.
pub fn on_grid(cg: &CoarseGrainer, grid: Grid, o: &FieldOptions) -> crate::Result<FieldMap> {
    check_options(o)?;
    if grid.len() > MAX_GRID_POINTS {
        return Err(crate::Error::Other(format!(
            "the grid would have {} x {} = {} points (more than {MAX_GRID_POINTS}): choose a larger --spacing",
            grid.nx,
            grid.nz,
            grid.len()
        )));
    }
    use rayon::prelude::*;
    let values: Vec<FieldValue> = (0..grid.len())
        .into_par_iter()
        .map(|k| cg.at(grid.x(k % grid.nx), grid.z(k / grid.nx)))
        .collect();
    Ok(FieldMap {
        options: *o,
        grid,
        values,
        cutoff: cg.smoothing.cutoff,
    })
}

/// Largest |σ_A − σ_B| over a common grid (any component) relative to the largest |σ| of
/// either, with the kernel of `o`; and that largest |σ| (N/m).
pub fn difference(a: &ResultSet, b: &ResultSet, o: &FieldOptions) -> crate::Result<(f64, f64)> {
    let d0 = a.summary.d0;
    let ca = CoarseGrainer::new(a, o.kernel, o.width * d0);
    let cb = CoarseGrainer::new(b, o.kernel, o.width * d0);
    let grid = Grid::covering(&[a, b], o.spacing * d0, ca.smoothing.cutoff);
    let fa = on_grid(&ca, grid, o)?;
    let fb = on_grid(&cb, grid, o)?;
    let (mut diff, mut scale) = (0.0f64, 0.0f64);
    for (x, y) in fa.values.iter().zip(&fb.values) {
        for k in 0..3 {
            diff = diff.max((x.s[k] - y.s[k]).abs());
            scale = scale.max(x.s[k].abs()).max(y.s[k].abs());
        }
    }
    Ok((if scale > 0.0 { diff / scale } else { 0.0 }, scale))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ∫ (b² + t²)^{3/2} dt, antiderivative.
    fn i3(t: f64, b: f64) -> f64 {
        let r = (t * t + b * b).sqrt();
        let log = if b > 0.0 { (t / b).asinh() } else { 0.0 };
        t * (2.0 * t * t + 5.0 * b * b) * r / 8.0 + 3.0 * b.powi(4) / 8.0 * log
    }

    /// Exact ∫ of the Lucy kernel along a line at distance b, t from t0 to t1 (|t| ≤ √(c²−b²)).
    fn lucy_exact(c: f64, b: f64, t0: f64, t1: f64) -> f64 {
        let norm = 5.0 / (std::f64::consts::PI * c * c);
        // ψ/norm = 1 − 6ρ²/c² + 8ρ³/c³ − 3ρ⁴/c⁴, ρ² = b² + t².
        let prim = |t: f64| {
            t - 6.0 / (c * c) * (b * b * t + t.powi(3) / 3.0) + 8.0 / c.powi(3) * i3(t, b)
                - 3.0 / c.powi(4)
                    * (b.powi(4) * t + 2.0 * b * b * t.powi(3) / 3.0 + t.powi(5) / 5.0)
        };
        norm * (prim(t1) - prim(t0))
    }

    #[test]
    fn gauss_legendre_is_exact_for_polynomials() {
        let gl = Gl::new(GL_POINTS);
        let v = gl.integrate(&|x: f64| x.powi(15) + 3.0 * x.powi(14), -1.0, 1.0);
        assert!((v - 6.0 / 15.0).abs() < 1e-14, "{v}");
    }

    /// The Lucy line integral against its closed form over many geometries: error below
    /// 1e-9 of ψ(0)·|l|.
    #[test]
    fn lucy_line_integral_matches_closed_form() {
        let c = 1.0;
        let sm = Smoothing::new(Kernel::Lucy, c);
        let gl = Gl::new(GL_POINTS);
        let mut worst = 0.0f64;
        for ia in 0..41 {
            for ib in 0..41 {
                let (px, pz) = (-1.7 + 0.09 * ia as f64, -1.3 + 0.07 * ib as f64);
                let (lx, lz): (f64, f64) = (0.9, 0.35);
                let l = (lx * lx + lz * lz).sqrt();
                let got = sm.line((px, pz), (0.0, 0.0), (lx, lz), &gl);
                // Along the unit direction u: the segment is t in [0, l]; p projects to tp at
                // distance b; with tau = t - tp the distance is sqrt(b² + tau²).
                let (ux, uz) = (lx / l, lz / l);
                let tp = px * ux + pz * uz;
                let b = (px * uz - pz * ux).abs();
                let exact = if b >= c {
                    0.0
                } else {
                    let h = (c * c - b * b).sqrt();
                    let (a0, a1) = ((-tp).max(-h), (l - tp).min(h));
                    if a1 > a0 {
                        lucy_exact(c, b, a0, a1) / l
                    } else {
                        0.0
                    }
                };
                worst = worst.max((got - exact).abs() / (5.0 / std::f64::consts::PI));
            }
        }
        println!("Lucy line integral, {GL_POINTS}-point Gauss–Legendre: worst error {worst:.2e} psi(0) |l|");
        assert!(worst < 1e-9, "worst {worst:e}");
    }

    #[test]
    fn kernels_are_normalised() {
        for k in [Kernel::Lucy, Kernel::Gauss] {
            let sm = Smoothing::new(k, 1.0);
            let gl = Gl::new(32);
            // ∫ψ dA = 2π ∫_0^c ψ(r) r dr.
            let v = 2.0
                * std::f64::consts::PI
                * gl.integrate(&|r: f64| sm.psi2(r * r) * r, 0.0, sm.cutoff);
            assert!((v - 1.0).abs() < 1e-12, "{k:?}: {v}");
            let m2 = 2.0
                * std::f64::consts::PI
                * gl.integrate(&|r: f64| sm.psi2(r * r) * r * r * r, 0.0, sm.cutoff);
            if k == Kernel::Lucy {
                assert!((m2 - 5.0 / 28.0).abs() < 1e-12, "Lucy second moment {m2}");
            }
        }
    }
}
