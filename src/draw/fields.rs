//! Drawings of coarse-grained fields (`pilestress fields`): the σ_zz colour map with the
//! principal axes of σ as crosses and the discs' outlines, and V(X) of the lowest mobile row
//! from the field and per particle.

use crate::io::ResultSet;
use crate::observe::fields::{CoarseGrainer, FieldMap, FieldOptions};
use crate::observe::principal;
use plotters::coord::Shift;
use plotters::prelude::*;

/// Tick labels with as many decimals as the tick step needs (no float noise).
fn ticks(range: f64) -> impl Fn(&f64) -> String {
    let step = range.abs().max(1e-300) / 8.0;
    let decimals = (-step.log10().floor()).clamp(0.0, 6.0) as usize;
    move |v: &f64| {
        let s = format!("{:.*}", decimals, v);
        if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
            s[1..].to_string()
        } else {
            s
        }
    }
}

/// Light yellow → orange → dark red, t in [0, 1].
fn colour(t: f64) -> RGBColor {
    const STOPS: [(f64, (f64, f64, f64)); 5] = [
        (0.0, (255.0, 255.0, 204.0)),
        (0.25, (254.0, 204.0, 92.0)),
        (0.5, (253.0, 141.0, 60.0)),
        (0.75, (227.0, 26.0, 28.0)),
        (1.0, (128.0, 0.0, 38.0)),
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    for w in STOPS.windows(2) {
        let ((t0, a), (t1, b)) = (w[0], w[1]);
        if t <= t1 {
            let u = (t - t0) / (t1 - t0);
            return RGBColor(
                (a.0 + u * (b.0 - a.0)).round() as u8,
                (a.1 + u * (b.1 - a.1)).round() as u8,
                (a.2 + u * (b.2 - a.2)).round() as u8,
            );
        }
    }
    RGBColor(128, 0, 38)
}

/// The σ_zz colour map (m0 g/d0) with principal-axis crosses every d0 and the discs' outlines.
pub fn sigma_zz_svg(r: &ResultSet, map: &FieldMap) -> String {
    let mut out = String::new();
    let d0 = r.summary.d0;
    let g = &map.grid;
    let (x0, x1) = (g.x(0) / d0, g.x(g.nx - 1) / d0);
    let (z0, z1) = (g.z(0) / d0, g.z(g.nz - 1) / d0);
    let plot_w = 820.0;
    let plot_h = plot_w * (z1 - z0) / (x1 - x0).max(1e-12);
    let size = (plot_w as u32 + 210, (plot_h as u32 + 110).max(320));
    {
        let root = SVGBackend::with_string(&mut out, size).into_drawing_area();
        let _ = draw_map(&root, r, map, (x0, x1, z0, z1));
        let _ = root.present();
    }
    out
}

fn draw_map(
    root: &DrawingArea<SVGBackend, Shift>,
    r: &ResultSet,
    map: &FieldMap,
    (x0, x1, z0, z1): (f64, f64, f64, f64),
) -> std::result::Result<(), Box<dyn std::error::Error>> {
    root.fill(&WHITE)?;
    let s = &r.summary;
    let d0 = s.d0;
    let unit = s.m0 * s.g / d0;
    let g = &map.grid;
    let h = g.h / d0;
    let (w, _) = root.dim_in_pixel();
    let (main, bar) = root.split_horizontally(w - 130);
    let vmax = map
        .values
        .iter()
        .map(|v| v.s[1] / unit)
        .fold(0.0, f64::max)
        .max(1e-300);
    let vmin = map.values.iter().map(|v| v.s[1] / unit).fold(0.0, f64::min);
    let title = format!(
        "{}: coarse-grained sigma_zz ({} kernel, W = {} d0, H = {} d0) [{}]",
        s.scene,
        map.options.kernel.name(),
        map.options.width,
        map.options.spacing,
        s.engine
    );
    let mut chart = ChartBuilder::on(&main)
        .caption(title, ("sans-serif", 16))
        .margin(12)
        .margin_bottom(34)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(x0 - 0.5 * h..x1 + 0.5 * h, z0 - 0.5 * h..z1 + 0.5 * h)?;
    let fx = ticks(x1 - x0);
    let fz = ticks(z1 - z0);
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x / d0")
        .y_desc("z / d0")
        .x_label_formatter(&fx)
        .y_label_formatter(&fz)
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 14))
        .draw()?;
    let span = (vmax - vmin).max(1e-300);
    chart.draw_series((0..g.nz).flat_map(|j| {
        (0..g.nx).filter_map(move |i| {
            let v = map.get(i, j);
            if v.s.iter().all(|c| *c == 0.0) {
                return None;
            }
            let (x, z) = (g.x(i) / d0, g.z(j) / d0);
            let c = colour((v.s[1] / unit - vmin) / span);
            Some(Rectangle::new(
                [(x - 0.5 * h, z - 0.5 * h), (x + 0.5 * h, z + 0.5 * h)],
                c.filled(),
            ))
        })
    }))?;
    // Disc outlines.
    chart.draw_series(r.particles.iter().map(|p| {
        let pts: Vec<(f64, f64)> = (0..=32)
            .map(|k| {
                let t = std::f64::consts::TAU * k as f64 / 32.0;
                (
                    (p.x + 0.5 * p.d * t.cos()) / d0,
                    (p.z + 0.5 * p.d * t.sin()) / d0,
                )
            })
            .collect();
        PathElement::new(pts, RGBColor(90, 90, 90).mix(0.5).stroke_width(1))
    }))?;
    // Principal axes every `every` d0 (at most ~45 across), arms ∝ the eigenvalues.
    let every = ((x1 - x0) / 45.0).ceil().max(1.0);
    let stride = ((every / h).round() as usize).max(1);
    chart.draw_series(crosses(map, d0, stride))?;
    colour_bar(&bar, vmin, vmax)?;
    main.draw(&Text::new(
        format!("crosses: principal axes of sigma every {every} d0, arm length ∝ eigenvalue (black compressive, blue tensile)"),
        (70, (main.dim_in_pixel().1 - 20) as i32),
        ("sans-serif", 12),
    ))?;
    Ok(())
}

/// Crosses of the principal axes of σ at every `stride`-th grid node, arms ∝ the eigenvalues
/// (black compressive, blue tensile), in d0.
fn crosses(map: &FieldMap, d0: f64, stride: usize) -> Vec<PathElement<(f64, f64)>> {
    let g = &map.grid;
    let h = g.h / d0;
    let mut emax = 0.0f64;
    for v in &map.values {
        let (a, b, _) = principal(v.s[0], v.s[1], v.s[2]);
        emax = emax.max(a.abs()).max(b.abs());
    }
    let arm = 0.45 * stride as f64 * h / emax.max(1e-300);
    let mut crosses = Vec::new();
    for j in (0..g.nz).step_by(stride) {
        for i in (0..g.nx).step_by(stride) {
            let v = map.get(i, j);
            if v.rho <= 0.0 || v.s.iter().all(|c| *c == 0.0) {
                continue;
            }
            let (a, b, phi) = principal(v.s[0], v.s[1], v.s[2]);
            let (x, z) = (g.x(i) / d0, g.z(j) / d0);
            let t = phi.to_radians();
            for (val, ang) in [(a, t), (b, t + std::f64::consts::FRAC_PI_2)] {
                let len = val.abs() * arm;
                let (dx, dz) = (len * ang.cos(), len * ang.sin());
                let col = if val >= 0.0 { BLACK } else { BLUE };
                crosses.push(PathElement::new(
                    vec![(x - dx, z - dz), (x + dx, z + dz)],
                    col.stroke_width(2),
                ));
            }
        }
    }
    crosses
}

/// The colour bar of σ_zz from `vmin` to `vmax` (in m0 g / d0).
fn colour_bar(
    bar: &DrawingArea<SVGBackend, Shift>,
    vmin: f64,
    vmax: f64,
) -> std::result::Result<(), Box<dyn std::error::Error>> {
    let span = (vmax - vmin).max(1e-300);
    let fb = ticks(span);
    let mut cb = ChartBuilder::on(bar)
        .margin_top(50)
        .margin_bottom(86)
        .margin_right(10)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..1.0, vmin..vmax)?;
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc("sigma_zz / (m0 g / d0)")
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 14))
        .y_label_formatter(&fb)
        .draw()?;
    let n = 100;
    cb.draw_series((0..n).map(|k| {
        let (a, b) = (
            vmin + span * k as f64 / n as f64,
            vmin + span * (k + 1) as f64 / n as f64,
        );
        Rectangle::new(
            [(0.0, a), (1.0, b)],
            colour((k as f64 + 0.5) / n as f64).filled(),
        )
    }))?;
    Ok(())
}

/// V(X) = σ_zz l/(m g) along the lowest mobile row: the field at the row's mean height
/// (a line) and stress.csv's V per particle (points).
pub fn v_row_svg(r: &ResultSet, o: &FieldOptions) -> String {
    let s = &r.summary;
    let d0 = s.d0;
    let Some(row1) = r.particles.iter().filter(|p| !p.fixed).map(|p| p.row).min() else {
        return String::new();
    };
    let ids: Vec<usize> = r
        .particles
        .iter()
        .filter(|p| p.row == row1)
        .map(|p| p.id)
        .collect();
    let zrow = ids.iter().map(|&i| r.particles[i].z).sum::<f64>() / ids.len() as f64;
    let (xl, xr) = ids
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |a, &i| {
            (a.0.min(r.particles[i].x), a.1.max(r.particles[i].x))
        });
    // X = (x − x_left)/l as in stress.csv: x_left from any particle of the row.
    let p0 = ids[0];
    let x_left = r.particles[p0].x - r.stress[p0].x_scaled * s.l;
    let unit = s.l / (s.mass * s.g);
    let cg = CoarseGrainer::new(r, o.kernel, o.width * d0);
    let n = 400;
    let (a, b) = (xl - d0, xr + d0);
    let line: Vec<(f64, f64)> = (0..=n)
        .map(|k| {
            let x = a + (b - a) * k as f64 / n as f64;
            ((x - x_left) / s.l, cg.at(x, zrow).s[1] * unit)
        })
        .collect();
    let pts: Vec<(f64, f64)> = ids
        .iter()
        .map(|&i| (r.stress[i].x_scaled, r.stress[i].v))
        .collect();
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (760, 460)).into_drawing_area();
        let _ = draw_row(&root, r, o, row1, &line, &pts);
        let _ = root.present();
    }
    out
}

fn draw_row(
    root: &DrawingArea<SVGBackend, Shift>,
    r: &ResultSet,
    o: &FieldOptions,
    row1: usize,
    line: &[(f64, f64)],
    pts: &[(f64, f64)],
) -> std::result::Result<(), Box<dyn std::error::Error>> {
    root.fill(&WHITE)?;
    let all = line.iter().chain(pts);
    let (mut x0, mut x1, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64);
    let mut y0 = 0.0f64;
    for &(x, y) in all {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    let y1 = if y1 > 0.0 { y1 * 1.25 } else { 1.0 };
    let mut chart = ChartBuilder::on(root)
        .caption(
            format!(
                "{}: V(X) along row {row1} [{}]",
                r.summary.scene, r.summary.engine
            ),
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    let fx = ticks(x1 - x0);
    let fy = ticks(y1 - y0);
    chart
        .configure_mesh()
        .x_desc("X = (x - x_left) / l")
        .y_desc("V = sigma_zz l / (m g)")
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .draw()?;
    let blue = RGBColor(31, 119, 180);
    let red = RGBColor(214, 39, 40);
    chart
        .draw_series(LineSeries::new(line.to_vec(), blue.stroke_width(2)))?
        .label(format!(
            "field at the row's height ({}, W = {} d0)",
            o.kernel.name(),
            o.width
        ))
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], blue.stroke_width(2)));
    chart
        .draw_series(pts.iter().map(|p| Circle::new(*p, 4, red.filled())))?
        .label("per particle (stress.csv)")
        .legend(move |(x, y)| Circle::new((x + 8, y), 4, red.filled()));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerMiddle)
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}
