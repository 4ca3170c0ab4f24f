//! Surface samples of a body's primitive shapes, for viewers that draw point clouds but not primitives (Rerun's
//! MCAP importer turns `foxglove.PointCloud` into points in the message's frame; it has no SceneUpdate or URDF
//! import). Points lie on the shapes' surfaces on a regular grid; the spacing grows so that a body never has more
//! than [`MAX_POINTS`] points.

use crate::math::DVec3;
use crate::scene::ShapeSpec;

use super::Geometry;

/// The most points one body is given.
pub const MAX_POINTS: usize = 60_000;

fn area(shape: &ShapeSpec) -> f64 {
    use std::f64::consts::PI;
    match *shape {
        ShapeSpec::Box([x, y, z]) => 2.0 * (x * y + y * z + x * z),
        ShapeSpec::Cylinder { radius, length } => 2.0 * PI * radius * (length + radius),
        ShapeSpec::Capsule { radius, length } => 2.0 * PI * radius * length + 4.0 * PI * radius * radius,
        ShapeSpec::Sphere(r) => 4.0 * PI * r * r,
    }
}

/// `n + 1` evenly spaced values from `a` to `b`, with `n` chosen for a step of at most `step`.
fn steps(a: f64, b: f64, step: f64) -> impl Iterator<Item = f64> {
    let n = (((b - a).abs() / step).ceil() as usize).clamp(1, 4096);
    (0..=n).map(move |k| a + (b - a) * k as f64 / n as f64)
}

/// A ring of radius `r` at height `z` (axis z), points about `step` apart.
fn ring(r: f64, z: f64, step: f64, out: &mut Vec<DVec3>) {
    let n = ((std::f64::consts::TAU * r / step).ceil() as usize).clamp(3, 4096);
    for k in 0..n {
        let a = std::f64::consts::TAU * k as f64 / n as f64;
        out.push(DVec3::new(r * a.cos(), r * a.sin(), z));
    }
}

/// Points on a sphere cap: rings of latitude from `from` to `to` (radians from the +z pole), centred at `c`.
fn sphere_band(r: f64, c: DVec3, from: f64, to: f64, step: f64, out: &mut Vec<DVec3>) {
    for lat in steps(from, to, step / r.max(1e-6)) {
        let mut band = Vec::new();
        ring(r * lat.sin(), r * lat.cos(), step, &mut band);
        if lat.sin() * r < step * 0.5 {
            band.truncate(1);
        }
        out.extend(band.into_iter().map(|p| p + c));
    }
}

fn shape_points(shape: &ShapeSpec, step: f64) -> Vec<DVec3> {
    let mut out = Vec::new();
    match *shape {
        ShapeSpec::Box([x, y, z]) => {
            let h = DVec3::new(x, y, z) * 0.5;
            for axis in 0..3 {
                let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
                for side in [-1.0, 1.0] {
                    for a in steps(-h[u], h[u], step) {
                        for b in steps(-h[v], h[v], step) {
                            let mut p = DVec3::ZERO;
                            p[axis] = side * h[axis];
                            p[u] = a;
                            p[v] = b;
                            out.push(p);
                        }
                    }
                }
            }
        }
        ShapeSpec::Cylinder { radius, length } => {
            for z in steps(-length / 2.0, length / 2.0, step) {
                ring(radius, z, step, &mut out);
            }
            for z in [-length / 2.0, length / 2.0] {
                for r in steps(0.0, radius, step).skip(1) {
                    ring(r, z, step, &mut out);
                }
                out.push(DVec3::new(0.0, 0.0, z));
            }
        }
        ShapeSpec::Capsule { radius, length } => {
            for z in steps(-length / 2.0, length / 2.0, step) {
                ring(radius, z, step, &mut out);
            }
            let half = std::f64::consts::FRAC_PI_2;
            sphere_band(radius, DVec3::new(0.0, 0.0, length / 2.0), 0.0, half, step, &mut out);
            sphere_band(radius, DVec3::new(0.0, 0.0, -length / 2.0), half, 2.0 * half, step, &mut out);
        }
        ShapeSpec::Sphere(r) => sphere_band(r, DVec3::ZERO, 0.0, std::f64::consts::PI, step, &mut out),
    }
    out
}

/// Points on the surfaces of `geometry`'s shapes, in the body frame, about `spacing` apart (farther for a large
/// body), each with its shape's colour.
pub fn surface_points(geometry: &[Geometry], spacing: f64) -> Vec<(DVec3, [f64; 3])> {
    let total: f64 = geometry.iter().map(|g| area(&g.shape)).sum();
    let step = spacing.max((total / MAX_POINTS as f64 * 1.3).sqrt()).max(1e-3);
    let mut out = Vec::new();
    for g in geometry {
        out.extend(shape_points(&g.shape, step).into_iter().map(|p| (g.local.transform_point(p), g.color)));
    }
    out.truncate(MAX_POINTS);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Iso;

    fn geo(shape: ShapeSpec) -> Vec<Geometry> {
        vec![Geometry { shape, local: Iso::IDENTITY, color: [1.0, 0.0, 0.0] }]
    }

    #[test]
    fn points_lie_on_the_surface() {
        let b = surface_points(&geo(ShapeSpec::Box([0.2, 0.1, 0.4])), 0.01);
        assert!(b.len() > 500);
        for (p, _) in &b {
            let on = [(p.x.abs() - 0.1).abs(), (p.y.abs() - 0.05).abs(), (p.z.abs() - 0.2).abs()];
            assert!(on.iter().any(|d| *d < 1e-9) && p.x.abs() <= 0.1 + 1e-9 && p.z.abs() <= 0.2 + 1e-9, "{p:?}");
        }
        for (p, _) in surface_points(&geo(ShapeSpec::Sphere(0.3)), 0.02) {
            assert!((p.length() - 0.3).abs() < 1e-9);
        }
        for (p, _) in surface_points(&geo(ShapeSpec::Capsule { radius: 0.05, length: 0.2 }), 0.01) {
            let axis = DVec3::new(0.0, 0.0, p.z.clamp(-0.1, 0.1));
            assert!(((p - axis).length() - 0.05).abs() < 1e-9, "{p:?}");
        }
    }

    #[test]
    fn a_huge_body_is_capped() {
        let p = surface_points(&geo(ShapeSpec::Box([900.0, 900.0, 1.0])), 0.01);
        assert!(!p.is_empty() && p.len() <= MAX_POINTS);
    }
}
