//! Walls: infinite planes (which can move with a prescribed velocity), the inside of a vertical
//! cylinder, and convex prisms (n vertical planes from a convex polygon). A wall is made of one or
//! more faces; the force on each wall is the sum over its faces.

use super::vec3::{Vec3, dot, norm2, scale, sub};
use crate::{Error, Result};

/// An infinite plane through `point` with unit `normal` pointing into the domain, moving with
/// `velocity`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Plane {
    /// A point of the plane, mm.
    pub point: Vec3,
    /// Unit normal pointing to where particles are.
    pub normal: Vec3,
    /// Velocity of the plane, mm/ms.
    pub velocity: Vec3,
}

/// The inside of the vertical cylinder with axis through (`cx`, `cy`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Cylinder {
    /// Axis x, mm.
    pub cx: f64,
    /// Axis y, mm.
    pub cy: f64,
    /// Radius, mm.
    pub radius: f64,
}

/// A wall, as a user describes it.
#[derive(Debug, Clone, PartialEq)]
pub enum Wall {
    /// A plane (it may move).
    Plane(Plane),
    /// The inside of a vertical cylinder.
    Cylinder(Cylinder),
    /// The inside of a vertical prism over a convex polygon (vertices counter-clockwise, mm).
    Prism {
        /// The polygon's vertices (x, y), counter-clockwise.
        vertices: Vec<[f64; 2]>,
    },
}

/// One contact surface of a wall.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Face {
    /// A plane: distance = (x − point)·normal.
    Plane(Plane),
    /// The inside of a vertical cylinder.
    Cylinder(Cylinder),
}

impl Face {
    /// For a particle at `x` with radius `r`: the overlap h > 0, the unit normal pointing from
    /// the wall to the particle and the wall's velocity at the contact; `None` if not touching.
    #[inline]
    pub fn contact(&self, x: Vec3, r: f64) -> Option<(f64, Vec3, Vec3)> {
        match *self {
            Face::Plane(Plane { point, normal, velocity }) => {
                let h = r - dot(sub(x, point), normal);
                (h > 0.0).then_some((h, normal, velocity))
            }
            Face::Cylinder(Cylinder { cx, cy, radius }) => {
                let (dx, dy) = (x[0] - cx, x[1] - cy);
                let rho2 = dx * dx + dy * dy;
                let reach = radius - r;
                if reach > 0.0 && rho2 <= reach * reach {
                    return None;
                }
                let rho = rho2.sqrt();
                let h = r + rho - radius;
                if h <= 0.0 || rho == 0.0 {
                    return None;
                }
                Some((h, [-dx / rho, -dy / rho, 0.0], [0.0; 3]))
            }
        }
    }

    /// Moves the face by its velocity over `dt`.
    pub fn advance(&mut self, dt: f64) {
        if let Face::Plane(Plane { point, velocity, .. }) = self {
            *point = [point[0] + velocity[0] * dt, point[1] + velocity[1] * dt, point[2] + velocity[2] * dt];
        }
    }
}

impl Wall {
    /// A plane through `point` with inward `normal` (normalised here), at rest.
    pub fn plane(point: Vec3, normal: Vec3) -> Self {
        let len = norm2(normal).sqrt();
        Wall::Plane(Plane { point, normal: scale(normal, 1.0 / len), velocity: [0.0; 3] })
    }

    /// The faces of this wall; checks the geometry.
    pub fn faces(&self) -> Result<Vec<Face>> {
        match self {
            Wall::Plane(p) => {
                let len = norm2(p.normal).sqrt();
                if len.is_nan() || len == 0.0 || len.is_infinite() {
                    return Err(Error::invalid(
                        "wall normal",
                        format!("{:?}", p.normal),
                        "a non-zero vector",
                    ));
                }
                Ok(vec![Face::Plane(Plane { normal: scale(p.normal, 1.0 / len), ..*p })])
            }
            Wall::Cylinder(c) => {
                if c.radius.is_nan() || c.radius <= 0.0 || c.radius.is_infinite() {
                    return Err(Error::invalid(
                        "cylinder radius",
                        format!("{} mm", c.radius),
                        "a radius > 0",
                    ));
                }
                Ok(vec![Face::Cylinder(*c)])
            }
            Wall::Prism { vertices } => {
                let n = vertices.len();
                if n < 3 {
                    return Err(Error::invalid("prism", format!("{n} vertices"), "at least 3 vertices"));
                }
                let mut faces = Vec::with_capacity(n);
                for k in 0..n {
                    let (a, b, c) = (vertices[k], vertices[(k + 1) % n], vertices[(k + 2) % n]);
                    let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
                    let turn = ex * (c[1] - b[1]) - ey * (c[0] - b[0]);
                    if turn.is_nan() || turn <= 0.0 {
                        return Err(Error::invalid(
                            "prism",
                            format!("vertex {} at ({}, {})", (k + 1) % n, b[0], b[1]),
                            "a convex polygon with counter-clockwise vertices",
                        ));
                    }
                    let len = (ex * ex + ey * ey).sqrt();
                    // Counter-clockwise: the inside is to the left of each edge.
                    faces.push(Face::Plane(Plane {
                        point: [a[0], a[1], 0.0],
                        normal: [-ey / len, ex / len, 0.0],
                        velocity: [0.0; 3],
                    }));
                }
                Ok(faces)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prism_faces_point_inwards_and_catch_particles_at_every_side() {
        let square = Wall::Prism { vertices: vec![[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]] };
        let faces = square.faces().unwrap();
        assert_eq!(faces.len(), 4);
        // A particle of radius 1 at the centre touches nothing; near each side it touches one face.
        assert!(faces.iter().all(|f| f.contact([5.0, 5.0, 3.0], 1.0).is_none()));
        for (x, want) in [([0.5, 5.0, 0.0], [1.0, 0.0, 0.0]), ([5.0, 9.8, 0.0], [0.0, -1.0, 0.0])] {
            let hits: Vec<_> = faces.iter().filter_map(|f| f.contact(x, 1.0)).collect();
            assert_eq!(hits.len(), 1);
            assert!(hits[0].1.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-15));
        }
        let clockwise = Wall::Prism { vertices: vec![[0.0, 0.0], [0.0, 10.0], [10.0, 10.0], [10.0, 0.0]] };
        assert!(clockwise.faces().is_err());
    }

    #[test]
    fn the_cylinder_pushes_towards_its_axis() {
        let f = Wall::Cylinder(Cylinder { cx: 0.0, cy: 0.0, radius: 10.0 }).faces().unwrap()[0];
        assert!(f.contact([8.0, 0.0, 1.0], 1.5).is_none());
        let (h, n, _) = f.contact([0.0, 9.0, 1.0], 1.5).unwrap();
        assert!((h - 0.5).abs() < 1e-12);
        assert_eq!(n, [0.0, -1.0, 0.0]);
    }
}
