//! Formworks: the cross-section a specimen is packed into (square, rectangle, circle, regular or
//! general convex polygon), with an optional fixed height, parsed from the `--formwork` specs of
//! issue 5, and the walls that realise it (a floor plus a prism or a cylinder).

use std::f64::consts::PI;

use crate::{Error, Result};

/// A formwork's cross-section, centred on the z axis, mm.
#[derive(Debug, Clone, PartialEq)]
pub enum Section {
    /// A W × D rectangle (a square for `cube:A`).
    Rect {
        /// Width along x, mm.
        w: f64,
        /// Depth along y, mm.
        d: f64,
    },
    /// A circle of diameter `d`, mm.
    Circle {
        /// Diameter, mm.
        d: f64,
    },
    /// A convex polygon, vertices counter-clockwise, mm.
    Polygon(Vec<[f64; 2]>),
}

/// A formwork: its spec as given, its section and its height (`None`: tall enough for the pour).
#[derive(Debug, Clone, PartialEq)]
pub struct Formwork {
    /// The spec it was parsed from.
    pub spec: String,
    /// The cross-section.
    pub section: Section,
    /// Fixed height, mm, if given.
    pub height_mm: Option<f64>,
}

fn bad(spec: &str, expected: &str) -> Error {
    Error::invalid("formwork", spec, expected)
}

fn positive(spec: &str, text: &str) -> Result<f64> {
    text.trim()
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite() && *v > 0.0)
        .ok_or_else(|| bad(spec, &format!("sizes that are numbers > 0 mm, not `{text}`")))
}

/// The edges of a closed polygon in order: (start, end, length).
fn edges(v: &[[f64; 2]]) -> impl Iterator<Item = ([f64; 2], [f64; 2], f64)> + '_ {
    (0..v.len()).map(move |k| {
        let (a, b) = (v[k], v[(k + 1) % v.len()]);
        (a, b, ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt())
    })
}

/// Twice the signed area of the triangle (a, b, c): positive if counter-clockwise.
fn turn(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0])
}

impl Formwork {
    /// Parses `cube:A`, `box:WxD`, `cylinder:D`, `prism:regular:N:SIDE` or
    /// `prism:poly:x1,y1;x2,y2;…`, each optionally followed by `:H` (the height), all in mm.
    pub fn parse(spec: &str) -> Result<Self> {
        let shapes = "cube:A, box:WxD, cylinder:D, prism:regular:N:SIDE or prism:poly:x1,y1;x2,y2;… (mm), optionally :H";
        let parts: Vec<&str> = spec.split(':').collect();
        let (section, rest): (Section, &[&str]) = match parts.as_slice() {
            ["cube", a, rest @ ..] => {
                let a = positive(spec, a)?;
                (Section::Rect { w: a, d: a }, rest)
            }
            ["box", wd, rest @ ..] => {
                let v: Vec<&str> = wd.split(['x', 'X', '×']).collect();
                if v.len() != 2 {
                    return Err(bad(spec, "box:WxD with two sizes in mm"));
                }
                (Section::Rect { w: positive(spec, v[0])?, d: positive(spec, v[1])? }, rest)
            }
            ["cylinder", d, rest @ ..] => (Section::Circle { d: positive(spec, d)? }, rest),
            ["prism", "regular", n, side, rest @ ..] => {
                let n: usize = n
                    .parse()
                    .ok()
                    .filter(|&n| (3..=1000).contains(&n))
                    .ok_or_else(|| bad(spec, "3 ≤ N ≤ 1000 sides"))?;
                let side = positive(spec, side)?;
                // Circumradius of a regular N-gon with this side; one edge parallel to x, at the bottom.
                let r = side / (2.0 * libm::sin(PI / n as f64));
                let v = (0..n)
                    .map(|k| {
                        let a = -PI / 2.0 - PI / n as f64 + 2.0 * PI * k as f64 / n as f64;
                        [r * libm::cos(a), r * libm::sin(a)]
                    })
                    .collect();
                (Section::Polygon(v), rest)
            }
            ["prism", "poly", points, rest @ ..] => {
                let v: Vec<[f64; 2]> = points
                    .split(';')
                    .map(|p| {
                        let xy: Vec<f64> = p.split(',').filter_map(|c| c.trim().parse().ok()).collect();
                        match xy.as_slice() {
                            [x, y] if x.is_finite() && y.is_finite() => Ok([*x, *y]),
                            _ => Err(bad(spec, &format!("points `x,y` separated by `;`, not `{p}`"))),
                        }
                    })
                    .collect::<Result<_>>()?;
                (Section::Polygon(Self::convex_ccw(spec, v)?), rest)
            }
            _ => return Err(bad(spec, shapes)),
        };
        let height_mm = match rest {
            [] => None,
            [h] => Some(positive(spec, h)?),
            _ => return Err(bad(spec, shapes)),
        };
        let f = Self { spec: spec.to_string(), section, height_mm };
        let area = f.area_mm2();
        if !(area.is_finite() && area > 0.0) {
            return Err(bad(
                spec,
                &format!("a cross-section of finite area > 0 mm² (this one has {area:e} mm²)"),
            ));
        }
        Ok(f)
    }

    /// Checks that `v` is a convex polygon; returns it counter-clockwise and centred on its
    /// centroid.
    fn convex_ccw(spec: &str, mut v: Vec<[f64; 2]>) -> Result<Vec<[f64; 2]>> {
        let n = v.len();
        if n < 3 {
            return Err(bad(spec, "a polygon of at least 3 points"));
        }
        let area2: f64 = (0..n).map(|k| v[k][0] * v[(k + 1) % n][1] - v[(k + 1) % n][0] * v[k][1]).sum();
        if area2 < 0.0 {
            v.reverse();
        }
        for k in 0..n {
            if turn(v[k], v[(k + 1) % n], v[(k + 2) % n]) <= 0.0 {
                return Err(bad(spec, "a convex polygon (no reflex or collinear vertex, no self-crossing)"));
            }
        }
        // Convex and simple: the edge directions turn by exactly one full circle.
        let mut total = 0.0;
        for k in 0..n {
            let (a, b, c) = (v[k], v[(k + 1) % n], v[(k + 2) % n]);
            let e1 = libm::atan2(b[1] - a[1], b[0] - a[0]);
            let e2 = libm::atan2(c[1] - b[1], c[0] - b[0]);
            let mut d = e2 - e1;
            while d <= -PI {
                d += 2.0 * PI;
            }
            while d > PI {
                d -= 2.0 * PI;
            }
            total += d;
        }
        if (total - 2.0 * PI).abs() > 1e-9 {
            return Err(bad(spec, "a convex polygon (no self-crossing)"));
        }
        let a = Section::Polygon(v.clone()).area_mm2();
        let (mut cx, mut cy) = (0.0, 0.0);
        for k in 0..n {
            let (p, q) = (v[k], v[(k + 1) % n]);
            let c = p[0] * q[1] - q[0] * p[1];
            cx += (p[0] + q[0]) * c;
            cy += (p[1] + q[1]) * c;
        }
        let (cx, cy) = (cx / (6.0 * a), cy / (6.0 * a));
        Ok(v.into_iter().map(|p| [p[0] - cx, p[1] - cy]).collect())
    }

    /// The cross-section's area, mm².
    pub fn area_mm2(&self) -> f64 {
        self.section.area_mm2()
    }

    /// The cross-section's perimeter, mm.
    pub fn perimeter_mm(&self) -> f64 {
        self.section.perimeter_mm()
    }

    /// The narrowest extent of the section (the smallest width over all directions), mm; the
    /// formwork must be at least 3 D_max wide by it.
    pub fn min_width_mm(&self) -> f64 {
        match &self.section {
            Section::Rect { w, d } => w.min(*d),
            Section::Circle { d } => *d,
            Section::Polygon(v) => {
                // For a convex polygon the width is smallest perpendicular to one of its edges.
                edges(v)
                    .map(|(a, b, len)| v.iter().map(|p| turn(a, b, *p).abs() / len).fold(0.0, f64::max))
                    .fold(f64::INFINITY, f64::min)
            }
        }
    }
}

impl Section {
    /// Signed distance from (x, y) to the boundary, mm: positive inside.
    pub fn inside_distance(&self, x: f64, y: f64) -> f64 {
        match self {
            Section::Rect { w, d } => (w / 2.0 - x.abs()).min(d / 2.0 - y.abs()),
            Section::Circle { d } => d / 2.0 - (x * x + y * y).sqrt(),
            Section::Polygon(v) => {
                edges(v).map(|(a, b, len)| turn(a, b, [x, y]) / len).fold(f64::INFINITY, f64::min)
            }
        }
    }

    /// The bounding box [x_min, y_min, x_max, y_max], mm.
    pub fn bounds(&self) -> [f64; 4] {
        match self {
            Section::Rect { w, d } => [-w / 2.0, -d / 2.0, w / 2.0, d / 2.0],
            Section::Circle { d } => [-d / 2.0, -d / 2.0, d / 2.0, d / 2.0],
            Section::Polygon(v) => {
                v.iter().fold([f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY], |b, p| {
                    [b[0].min(p[0]), b[1].min(p[1]), b[2].max(p[0]), b[3].max(p[1])]
                })
            }
        }
    }

    /// The area of the points at least `delta` inside the boundary, mm² (0 if none).
    pub fn inset_area_mm2(&self, delta: f64) -> f64 {
        match self {
            Section::Rect { w, d } => (w - 2.0 * delta).max(0.0) * (d - 2.0 * delta).max(0.0),
            Section::Circle { d } => PI * (d / 2.0 - delta).max(0.0).powi(2),
            Section::Polygon(v) => {
                // Intersect consecutive edges moved inwards by delta; a convex polygon whose
                // edges all survive stays convex with the same orientation.
                let n = v.len();
                let shifted: Vec<([f64; 2], [f64; 2])> = edges(v)
                    .map(|(a, b, len)| {
                        let nrm = [-(b[1] - a[1]) / len * delta, (b[0] - a[0]) / len * delta];
                        ([a[0] + nrm[0], a[1] + nrm[1]], [b[0] - a[0], b[1] - a[1]])
                    })
                    .collect();
                let inset: Vec<[f64; 2]> = (0..n)
                    .map(|k| {
                        let ((p, r), (q, s)) = (shifted[(k + n - 1) % n], shifted[k]);
                        let den = r[0] * s[1] - r[1] * s[0];
                        let t = ((q[0] - p[0]) * s[1] - (q[1] - p[1]) * s[0]) / den;
                        [p[0] + t * r[0], p[1] + t * r[1]]
                    })
                    .collect();
                let ok = (0..n).all(|k| {
                    let (a, b) = (inset[k], inset[(k + 1) % n]);
                    (b[0] - a[0]) * shifted[k].1[0] + (b[1] - a[1]) * shifted[k].1[1] > 0.0
                });
                if ok { Section::Polygon(inset).area_mm2() } else { 0.0 }
            }
        }
    }

    /// Area, mm².
    pub fn area_mm2(&self) -> f64 {
        match self {
            Section::Rect { w, d } => w * d,
            Section::Circle { d } => PI * d * d / 4.0,
            Section::Polygon(v) => {
                let n = v.len();
                0.5 * (0..n).map(|k| v[k][0] * v[(k + 1) % n][1] - v[(k + 1) % n][0] * v[k][1]).sum::<f64>()
            }
        }
    }

    /// Perimeter, mm.
    pub fn perimeter_mm(&self) -> f64 {
        match self {
            Section::Rect { w, d } => 2.0 * (w + d),
            Section::Circle { d } => PI * d,
            Section::Polygon(v) => edges(v).map(|(_, _, len)| len).sum(),
        }
    }
}

/// The formwork spec of a clone of `shape` (`cube`, `cylinder` or `prism`, the latter as
/// `prism` = `regular:N`) with cross-section `area_mm2`, mm². The side of a regular N-gon of
/// area A is √(4 A tan(π/N) / N); `tan` is `libm`'s, so the spec (which goes into recipes) is
/// the same on every platform.
pub fn clone_spec(shape: &str, prism: &str, area_mm2: f64) -> Result<String> {
    Ok(match shape {
        "cube" => format!("cube:{:?}", area_mm2.sqrt()),
        "cylinder" => format!("cylinder:{:?}", (4.0 * area_mm2 / PI).sqrt()),
        "prism" => {
            let n: usize = match prism.split(':').collect::<Vec<_>>().as_slice() {
                ["regular", n] => n.parse().ok().filter(|&n| n >= 3),
                _ => None,
            }
            .ok_or_else(|| Error::invalid("prism", prism, "regular:N with N ≥ 3"))?;
            let side = (4.0 * area_mm2 * libm::tan(PI / n as f64) / n as f64).sqrt();
            format!("prism:regular:{n}:{side:?}")
        }
        other => return Err(Error::invalid("shapes", other, "cube, cylinder or prism")),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inset_areas_and_inside_distances_follow_closed_forms() {
        let d = 10.0;
        let cube = Formwork::parse("cube:100").unwrap().section;
        assert!((cube.inset_area_mm2(d) - 80.0 * 80.0).abs() < 1e-9);
        assert!((cube.inside_distance(45.0, 0.0) - 5.0).abs() < 1e-12);
        let circle = Formwork::parse("cylinder:100").unwrap().section;
        assert!((circle.inset_area_mm2(d) - PI * 40.0 * 40.0).abs() < 1e-9);
        assert!((circle.inside_distance(0.0, -30.0) - 20.0).abs() < 1e-12);
        // A regular N-gon inset by δ is similar, with the inradius reduced by δ.
        for n in [3, 4, 6] {
            let f = Formwork::parse(&format!("prism:regular:{n}:80")).unwrap();
            let r_in = 80.0 / (2.0 * (PI / n as f64).tan());
            let want = f.area_mm2() * ((r_in - d) / r_in).powi(2);
            assert!((f.section.inset_area_mm2(d) - want).abs() < 1e-9 * want, "n = {n}");
            assert!((f.section.inside_distance(0.0, 0.0) - r_in).abs() < 1e-9);
            assert!(f.section.inside_distance(0.0, -r_in - 1.0) < 0.0);
            assert_eq!(f.section.inset_area_mm2(r_in + 1.0), 0.0);
        }
        let b = Formwork::parse("box:100x40").unwrap().section.bounds();
        assert_eq!(b, [-50.0, -20.0, 50.0, 20.0]);
    }

    #[test]
    fn perimeter_over_root_area_matches_reference_for_each_shape() {
        // docs/REFERENCE.md §5: P/√A for circle, regular hexagon, square, rectangle 1:2, equilateral triangle.
        for (spec, want) in [
            ("cylinder:169.26", 2.0 * PI.sqrt()),
            ("prism:regular:6:10", 3.7224),
            ("cube:150", 4.0),
            ("box:100x200", 4.2426),
            ("prism:regular:3:7", 4.5590),
        ] {
            let f = Formwork::parse(spec).unwrap();
            let ratio = f.perimeter_mm() / f.area_mm2().sqrt();
            assert!((ratio - want).abs() < 1e-4, "{spec}: {ratio}");
        }
        // Closed forms: a regular N-gon of side s has area N s²/(4 tan(π/N)).
        let f = Formwork::parse("prism:regular:5:20:300").unwrap();
        let want = 5.0 * 400.0 / (4.0 * (PI / 5.0).tan());
        assert!((f.area_mm2() - want).abs() < 1e-9 * want);
        assert_eq!(f.height_mm, Some(300.0));
        assert!((Formwork::parse("cylinder:150:300").unwrap().area_mm2() - PI * 75.0 * 75.0).abs() < 1e-9);
    }

    #[test]
    fn polygons_are_checked_oriented_and_centred() {
        // Clockwise input is accepted and turned counter-clockwise; the centroid moves to 0.
        let f = Formwork::parse("prism:poly:0,0;0,10;20,10;20,0").unwrap();
        assert!((f.area_mm2() - 200.0).abs() < 1e-12);
        assert!((f.min_width_mm() - 10.0).abs() < 1e-12);
        if let Section::Polygon(v) = &f.section {
            let (sx, sy) = v.iter().fold((0.0, 0.0), |(a, b), p| (a + p[0], b + p[1]));
            assert!(sx.abs() < 1e-9 && sy.abs() < 1e-9);
        }
        for bad_spec in [
            "prism:poly:0,0;10,0;5,2;10,10;0,10", // reflex vertex
            "prism:poly:0,0;10,0;0,10;10,10",     // self-crossing
            "prism:poly:0,0;10,0",
            "prism:poly:0,0;a,b;1,1",
            "prism:regular:2:10",
            "sphere:10",
            "cube:0",
            "cube:-5",
            "box:10",
            "cylinder:10:0",
            "cube:10:20:30",
        ] {
            match Formwork::parse(bad_spec) {
                Err(Error::InvalidParameter { name, .. }) => assert_eq!(name, "formwork", "{bad_spec}"),
                other => panic!("{bad_spec}: {other:?}"),
            }
        }
    }

    #[test]
    fn min_width_fits_the_section() {
        let tri = Formwork::parse("prism:regular:3:10").unwrap();
        // The height of an equilateral triangle of side 10.
        assert!((tri.min_width_mm() - 10.0 * 3f64.sqrt() / 2.0).abs() < 1e-9);
        assert_eq!(Formwork::parse("box:40x90").unwrap().min_width_mm(), 40.0);
    }
}
