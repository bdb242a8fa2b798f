//! The pictures of a result: the stress–strain plot, the crack render, and for spall the
//! space–time picture, the fragments and a VTK series. Written beside the store, under
//! `<store>/pictures/`.

use crate::load::{self, Case};
use crate::store::Store;
use crate::{Error, Result};

/// Where the pictures of result `id` are kept: `<store>/pictures/<id>.<what>.png`.
pub fn picture_path(store: &Store, id: &str, what: &str) -> std::path::PathBuf {
    store.root().join("pictures").join(format!("{id}.{what}.png"))
}

/// The space–time picture of axial stress and the fragments picture of a spall result.
fn spall_pictures(store: &Store, id: &str, sp: &crate::load::SpallRun, d: &[f64], shape: &str) -> Result<()> {
    use crate::report::render::{View, render_colors};
    use crate::report::spacetime::{self, SpacetimeStyle};
    let planes = sp.profile_z_mm.len();
    let mut series = crate::spall1d::Series::default();
    for (t, row) in sp.t_ms.iter().zip(&sp.profile_mpa) {
        for (k, (z, s)) in sp.profile_z_mm.iter().zip(row).enumerate() {
            series.t_ms.push(*t);
            series.segment.push(k as u32);
            series.x_mm.push(*z);
            series.v_mm_per_ms.push(0.0);
            series.strain.push(*s);
        }
    }
    let full = sp.profile_mpa.iter().flatten().fold(0.0f64, |m, s| m.max(s.abs())).max(1e-12);
    let style = SpacetimeStyle {
        title: "spall: axial stress over position and time",
        quantity: "stress, MPa",
        width: 1000,
        height: 800,
        tension_full: 0.5 * full,
        compression_full: full,
    };
    let dz = sp.profile_z_mm.get(1).map_or(1.0, |z1| z1 - sp.profile_z_mm[0]);
    spacetime::draw(&picture_path(store, id, "spacetime"), &series, planes, dz, &[], &style)?;
    let palette = [
        [0.85, 0.2, 0.15],
        [0.17, 0.42, 0.8],
        [0.25, 0.65, 0.3],
        [0.9, 0.7, 0.1],
        [0.55, 0.3, 0.7],
        [0.2, 0.7, 0.75],
    ];
    let colors: Vec<[f64; 3]> = sp
        .fragment_of
        .iter()
        .map(|&f| if f == u32::MAX { [0.75, 0.75, 0.75] } else { palette[f as usize % palette.len()] })
        .collect();
    let legend = format!(
        "{} spall of a {shape}: {} fragments (colours), debris grey",
        &id[..12],
        sp.report.fragments.len()
    );
    render_colors(&picture_path(store, id, "fragments"), &sp.x_mm, d, &colors, View::Side, &legend, 700)?;
    crate::report::vtk::write_series(
        &store.root().join("pictures").join(format!("{id}.vtk")),
        "spall",
        &sp.frames,
        d,
    )?;
    Ok(())
}

/// The stress–strain (or plate-force) plot and the crack picture of a result.
pub(super) fn write_pictures(
    store: &Store,
    id: &str,
    case: &Case,
    out: &load::Loaded,
    d: &[f64],
    shape: &str,
) -> Result<()> {
    use crate::report::plot::{Line, Plot, line_plot};
    use crate::report::render::{View, render_marked};
    let dir = store.root().join("pictures");
    std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
    let common = out.report.common();
    let title = format!("{} {} of a {shape}, {} particles", &id[..12], common.kind, common.count);
    let axes = case.get().history_axes();
    let x = |s: &load::Sample| if axes.x_is_time { s.t_ms } else { 1000.0 * s.strain };
    let broken: Vec<(f64, f64)> = out.series.iter().map(|s| (x(s), s.broken as f64)).collect();
    let pts: Vec<(f64, f64)> = out.series.iter().map(|s| (x(s), s.stress_mpa)).collect();
    let (x_label, y_label) = (axes.x_label, axes.y_label);
    let lines = [Line { name: "stress", color: [30, 80, 180], points: &pts }];
    let plot = Plot {
        title: &title,
        x_label,
        y_label,
        lines: &lines,
        right: Some((Line { name: "broken bonds", color: [200, 60, 30], points: &broken }, "broken bonds")),
    };
    line_plot(&picture_path(store, id, "stress_strain"), &plot, 800, 500)?;
    if let Some(sp) = &out.spall {
        spall_pictures(store, id, sp, d, shape)?;
    }
    let legend = format!(
        "{} {} of a {shape}: {} bonds broken (red), load zone white",
        &id[..12],
        common.kind,
        common.broken
    );
    render_marked(&picture_path(store, id, "cracks"), &out.x_mm, d, &out.marks, View::Side, &legend, 700)
}
