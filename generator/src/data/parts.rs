//! Parametric surface parts: each can report its area, sample a point uniformly on its surface,
//! tell whether a point lies strictly inside it, and measure a point's distance to its surface.
//!
//! A shape is a union of parts; sampling it means picking parts by area and dropping points
//! that fall inside another part, which leaves a uniform density on the visible surface of the
//! union with no interior walls (see [`sample_union`]).

use nalgebra::{Rotation3, Vector3};
use rand::{Rng, RngExt};

/// A point or vector (f64 during construction and sampling; clouds are f32).
pub type V = Vector3<f64>;

/// Strictness of "inside": points within this distance of a part's surface count as outside,
/// so coincident faces of touching parts are kept.
pub const INSIDE_MARGIN: f64 = 1e-6;

/// A convex hexahedron with planar faces (boxes, slanted legs, swept wing panels, cabins).
///
/// Corners: 0–3 one end (a loop), 4–7 the other end (the same loop order).
#[derive(Debug, Clone)]
pub struct Hex {
    faces: Vec<Face>,
}

#[derive(Debug, Clone)]
struct Face {
    /// Quad corners in order.
    quad: [V; 4],
    /// Outward unit normal.
    normal: V,
    /// Plane offset: normal · p = offset on the face.
    offset: f64,
    area: f64,
    /// Area of the first triangle (0, 1, 2), for sampling.
    tri0: f64,
}

fn tri_area(a: &V, b: &V, c: &V) -> f64 {
    0.5 * (b - a).cross(&(c - a)).norm()
}

fn sample_tri(rng: &mut impl Rng, a: &V, b: &V, c: &V) -> V {
    let (mut u, mut v): (f64, f64) = (rng.random(), rng.random());
    if u + v > 1.0 {
        u = 1.0 - u;
        v = 1.0 - v;
    }
    a + (b - a) * u + (c - a) * v
}

impl Hex {
    /// From 8 corners (0–3 one end, 4–7 the other, same loop order).
    pub fn new(c: [V; 8]) -> Self {
        let centre = c.iter().fold(V::zeros(), |s, p| s + p) / 8.0;
        let quads = [
            [c[0], c[1], c[2], c[3]],
            [c[4], c[5], c[6], c[7]],
            [c[0], c[1], c[5], c[4]],
            [c[1], c[2], c[6], c[5]],
            [c[2], c[3], c[7], c[6]],
            [c[3], c[0], c[4], c[7]],
        ];
        let faces = quads
            .into_iter()
            .map(|q| {
                let mut normal = (q[1] - q[0]).cross(&(q[2] - q[0]));
                if normal.norm() < 1e-14 {
                    normal = (q[2] - q[0]).cross(&(q[3] - q[0]));
                }
                let mut normal = normal.normalize();
                let mid = (q[0] + q[1] + q[2] + q[3]) / 4.0;
                if normal.dot(&(mid - centre)) < 0.0 {
                    normal = -normal;
                }
                let tri0 = tri_area(&q[0], &q[1], &q[2]);
                let area = tri0 + tri_area(&q[0], &q[2], &q[3]);
                Face {
                    quad: q,
                    normal,
                    offset: normal.dot(&q[0]),
                    area,
                    tri0,
                }
            })
            .collect();
        Self { faces }
    }

    /// An oriented box: centre, half extents along the rotated x, y, z axes.
    pub fn cuboid(centre: V, half: V, rot: Rotation3<f64>) -> Self {
        let h = half;
        let corner =
            |sx: f64, sy: f64, sz: f64| centre + rot * V::new(sx * h.x, sy * h.y, sz * h.z);
        Self::new([
            corner(-1.0, -1.0, -1.0),
            corner(1.0, -1.0, -1.0),
            corner(1.0, 1.0, -1.0),
            corner(-1.0, 1.0, -1.0),
            corner(-1.0, -1.0, 1.0),
            corner(1.0, -1.0, 1.0),
            corner(1.0, 1.0, 1.0),
            corner(-1.0, 1.0, 1.0),
        ])
    }

    /// A bar between two end centres with rectangular cross-sections of the given half widths
    /// (across `side`, and across the third axis), e.g. a slanted leg.
    pub fn bar(a: V, b: V, side: V, half_w: f64, half_d: f64) -> Self {
        let axis = (b - a).normalize();
        let u = (side - axis * side.dot(&axis)).normalize();
        let w = axis.cross(&u);
        let sec = |p: V| {
            [
                p - u * half_w - w * half_d,
                p + u * half_w - w * half_d,
                p + u * half_w + w * half_d,
                p - u * half_w + w * half_d,
            ]
        };
        let (s, e) = (sec(a), sec(b));
        Self::new([s[0], s[1], s[2], s[3], e[0], e[1], e[2], e[3]])
    }

    fn area(&self) -> f64 {
        self.faces.iter().map(|f| f.area).sum()
    }

    fn sample(&self, rng: &mut impl Rng) -> V {
        let total = self.area();
        let mut pick = rng.random::<f64>() * total;
        for f in &self.faces {
            if pick < f.area || std::ptr::eq(f, self.faces.last().expect("6 faces")) {
                let q = &f.quad;
                return if rng.random::<f64>() * f.area < f.tri0 {
                    sample_tri(rng, &q[0], &q[1], &q[2])
                } else {
                    sample_tri(rng, &q[0], &q[2], &q[3])
                };
            }
            pick -= f.area;
        }
        unreachable!("the last face takes the remainder")
    }

    fn contains(&self, p: &V) -> bool {
        self.faces
            .iter()
            .all(|f| f.normal.dot(p) - f.offset < -INSIDE_MARGIN)
    }

    fn distance(&self, p: &V) -> f64 {
        // Distance to the nearest face plane; exact for points on or inside the hull.
        self.faces
            .iter()
            .map(|f| (f.normal.dot(p) - f.offset).abs())
            .fold(f64::INFINITY, f64::min)
    }
}

/// A surface of revolution: radius r(s) (piecewise linear) along an axis, with optional end
/// caps (fuselages, nacelles, wheels, pedestals, round tops, legs).
#[derive(Debug, Clone)]
pub struct Revolution {
    origin: V,
    rot: Rotation3<f64>,
    /// Profile (s, r), s increasing along the local z axis.
    profile: Vec<(f64, f64)>,
    caps: (bool, bool),
    /// Lateral area of each profile segment, then the two caps.
    seg_area: Vec<f64>,
    cap_area: (f64, f64),
}

impl Revolution {
    /// The surface around the local z axis of the frame (`origin`, `rot`), radius `profile`
    /// (s, r) with s increasing; `caps` closes the start and end with disks.
    pub fn new(
        origin: V,
        rot: Rotation3<f64>,
        profile: Vec<(f64, f64)>,
        caps: (bool, bool),
    ) -> Self {
        assert!(profile.len() >= 2, "a profile has at least two stations");
        let seg_area = profile
            .windows(2)
            .map(|w| {
                let ((s0, r0), (s1, r1)) = (w[0], w[1]);
                let slant = ((s1 - s0).powi(2) + (r1 - r0).powi(2)).sqrt();
                std::f64::consts::PI * (r0 + r1) * slant
            })
            .collect();
        let disk = |r: f64| std::f64::consts::PI * r * r;
        let first = profile[0].1;
        let last = profile[profile.len() - 1].1;
        let cap_area = (
            if caps.0 { disk(first) } else { 0.0 },
            if caps.1 { disk(last) } else { 0.0 },
        );
        Self {
            origin,
            rot,
            profile,
            caps,
            seg_area,
            cap_area,
        }
    }

    /// A capped cylinder from `a` to `b` of radius `r`.
    pub fn cylinder(a: V, b: V, r: f64) -> Self {
        let axis = b - a;
        let len = axis.norm();
        let rot = Rotation3::rotation_between(&V::z(), &axis)
            .unwrap_or_else(|| Rotation3::from_axis_angle(&V::x_axis(), std::f64::consts::PI));
        Self::new(a, rot, vec![(0.0, r), (len, r)], (true, true))
    }

    fn area(&self) -> f64 {
        self.seg_area.iter().sum::<f64>() + self.cap_area.0 + self.cap_area.1
    }

    fn local(&self, p: &V) -> V {
        self.rot.inverse() * (p - self.origin)
    }

    fn radius_at(&self, s: f64) -> Option<f64> {
        let (s0, s1) = (self.profile[0].0, self.profile[self.profile.len() - 1].0);
        if s < s0 || s > s1 {
            return None;
        }
        let w = self
            .profile
            .windows(2)
            .find(|w| s <= w[1].0)
            .unwrap_or(&self.profile[self.profile.len() - 2..]);
        let ((a, ra), (b, rb)) = (w[0], w[1]);
        let t = if b > a { (s - a) / (b - a) } else { 0.0 };
        Some(ra + t * (rb - ra))
    }

    fn sample(&self, rng: &mut impl Rng) -> V {
        let total = self.area();
        let mut pick = rng.random::<f64>() * total;
        let theta = rng.random::<f64>() * std::f64::consts::TAU;
        let (c, s) = (theta.cos(), theta.sin());
        let disk = |rng: &mut dyn FnMut() -> f64, r: f64| r * rng().sqrt();
        if pick < self.cap_area.0 {
            let r = disk(&mut || rng.random::<f64>(), self.profile[0].1);
            return self.origin + self.rot * V::new(r * c, r * s, self.profile[0].0);
        }
        pick -= self.cap_area.0;
        if pick < self.cap_area.1 {
            let last = self.profile[self.profile.len() - 1];
            let r = disk(&mut || rng.random::<f64>(), last.1);
            return self.origin + self.rot * V::new(r * c, r * s, last.0);
        }
        pick -= self.cap_area.1;
        for (i, a) in self.seg_area.iter().enumerate() {
            if pick < *a || i == self.seg_area.len() - 1 {
                let ((s0, r0), (s1, r1)) = (self.profile[i], self.profile[i + 1]);
                // On a frustum the area density along t is ∝ r(t) (linear): invert its CDF.
                let u: f64 = rng.random();
                let t = if (r1 - r0).abs() < 1e-12 {
                    u
                } else {
                    let (a2, b2) = (r1 - r0, 2.0 * r0);
                    let target = u * (r0 + r1);
                    // a2 t² + b2 t − target = 0
                    (-b2 + (b2 * b2 + 4.0 * a2 * target).sqrt()) / (2.0 * a2)
                };
                let r = r0 + t * (r1 - r0);
                let z = s0 + t * (s1 - s0);
                return self.origin + self.rot * V::new(r * c, r * s, z);
            }
            pick -= a;
        }
        unreachable!("the last segment takes the remainder")
    }

    fn contains(&self, p: &V) -> bool {
        let l = self.local(p);
        let (s0, s1) = (self.profile[0].0, self.profile[self.profile.len() - 1].0);
        if l.z <= s0 + INSIDE_MARGIN || l.z >= s1 - INSIDE_MARGIN {
            return false;
        }
        let r = self.radius_at(l.z).unwrap_or(0.0);
        (l.x * l.x + l.y * l.y).sqrt() < r - INSIDE_MARGIN
    }

    fn distance(&self, p: &V) -> f64 {
        let l = self.local(p);
        let rho = (l.x * l.x + l.y * l.y).sqrt();
        let mut best = f64::INFINITY;
        // Lateral segments: distance to the segment in the (s, r) half-plane.
        for w in self.profile.windows(2) {
            let (a, b) = (
                nalgebra::Vector2::new(w[0].0, w[0].1),
                nalgebra::Vector2::new(w[1].0, w[1].1),
            );
            let q = nalgebra::Vector2::new(l.z, rho);
            let ab = b - a;
            let t = ((q - a).dot(&ab) / ab.norm_squared().max(1e-30)).clamp(0.0, 1.0);
            best = best.min((a + ab * t - q).norm());
        }
        let ends = [
            (self.caps.0, self.profile[0]),
            (self.caps.1, self.profile[self.profile.len() - 1]),
        ];
        for (capped, (s, r)) in ends {
            if capped && rho <= r + 1e-9 {
                best = best.min((l.z - s).abs());
            }
        }
        best
    }
}

/// A 2-D superellipse |x/a|ⁿ + |y/b|ⁿ ≤ 1 centred at (cx, cy).
#[derive(Debug, Clone, Copy)]
pub struct Superellipse {
    /// Centre x.
    pub cx: f64,
    /// Centre y.
    pub cy: f64,
    /// Half width.
    pub a: f64,
    /// Half height.
    pub b: f64,
    /// Exponent (2 = ellipse; larger is boxier).
    pub n: f64,
}

impl Superellipse {
    fn value(&self, x: f64, y: f64) -> f64 {
        ((x - self.cx) / self.a).abs().powf(self.n) + ((y - self.cy) / self.b).abs().powf(self.n)
    }

    fn point(&self, theta: f64) -> (f64, f64) {
        let (c, s) = (theta.cos(), theta.sin());
        let e = 2.0 / self.n;
        (
            self.cx + self.a * c.signum() * c.abs().powf(e),
            self.cy + self.b * s.signum() * s.abs().powf(e),
        )
    }
}

/// A flat plate: a 2-D region (a union of superellipses minus others) extruded along the local
/// z axis by ± `half_thickness`; an optional circular hole goes through the +z face only
/// (a guitar's sound hole). Guitar bodies, oval and round table tops.
#[derive(Debug, Clone)]
pub struct Plate {
    origin: V,
    rot: Rotation3<f64>,
    union: Vec<Superellipse>,
    minus: Vec<Superellipse>,
    half_thickness: f64,
    hole: Option<(f64, f64, f64)>,
    bounds: (f64, f64, f64, f64),
    /// Area of the −z face (the region).
    face_area: f64,
    /// Area of the +z face (the region minus the hole).
    top_area: f64,
    perimeter: f64,
    /// Boundary segments of the rim: (curve, θ0, θ1, cumulative length at the segment's end).
    rim: Vec<(usize, f64, f64, f64)>,
}

/// Steps per curve when tabulating the rim's arc length.
const RIM_STEPS: usize = 4096;

impl Plate {
    /// The plate of `union` \ `minus` in the local xy plane, `half_thickness` along local z.
    pub fn new(
        origin: V,
        rot: Rotation3<f64>,
        union: Vec<Superellipse>,
        minus: Vec<Superellipse>,
        half_thickness: f64,
        hole: Option<(f64, f64, f64)>,
    ) -> Self {
        let mut b = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for e in &union {
            b.0 = b.0.min(e.cx - e.a);
            b.1 = b.1.max(e.cx + e.a);
            b.2 = b.2.min(e.cy - e.b);
            b.3 = b.3.max(e.cy + e.b);
        }
        let mut plate = Self {
            origin,
            rot,
            union,
            minus,
            half_thickness,
            hole,
            bounds: b,
            face_area: 0.0,
            top_area: 0.0,
            perimeter: 0.0,
            rim: Vec::new(),
        };
        // Areas by deterministic quadrature (a 400 × 400 grid; perimeter by 4096 steps each).
        let (n, (x0, x1, y0, y1)) = (400, plate.bounds);
        let cell = (x1 - x0) * (y1 - y0) / (n * n) as f64;
        let (mut inside, mut top) = (0usize, 0usize);
        for i in 0..n {
            for j in 0..n {
                let x = x0 + (i as f64 + 0.5) * (x1 - x0) / n as f64;
                let y = y0 + (j as f64 + 0.5) * (y1 - y0) / n as f64;
                if plate.in_region(x, y) {
                    inside += 1;
                    top += !plate.in_hole(x, y) as usize;
                }
            }
        }
        plate.face_area = inside as f64 * cell;
        plate.top_area = top as f64 * cell;
        let mut per = 0.0;
        let mut rim = Vec::new();
        for (k, e) in plate.union.iter().chain(&plate.minus).enumerate() {
            let is_minus = k >= plate.union.len();
            for s in 0..RIM_STEPS {
                let t0 = std::f64::consts::TAU * s as f64 / RIM_STEPS as f64;
                let t1 = std::f64::consts::TAU * (s + 1) as f64 / RIM_STEPS as f64;
                let (p, q) = (e.point(t0), e.point(t1));
                let mid = e.point(0.5 * (t0 + t1));
                if plate.on_boundary(k, is_minus, mid.0, mid.1) {
                    per += ((q.0 - p.0).powi(2) + (q.1 - p.1).powi(2)).sqrt();
                    rim.push((k, t0, t1, per));
                }
            }
        }
        plate.perimeter = per;
        plate.rim = rim;
        plate
    }

    fn in_region(&self, x: f64, y: f64) -> bool {
        self.union.iter().any(|e| e.value(x, y) < 1.0)
            && !self.minus.iter().any(|e| e.value(x, y) < 1.0)
    }

    /// Whether a point of curve `k` (a union member, or a minus member) is on the region's
    /// boundary.
    fn on_boundary(&self, k: usize, is_minus: bool, x: f64, y: f64) -> bool {
        if is_minus {
            self.union.iter().any(|e| e.value(x, y) < 1.0)
        } else {
            !self
                .union
                .iter()
                .enumerate()
                .any(|(j, e)| j != k && e.value(x, y) < 1.0)
                && !self.minus.iter().any(|e| e.value(x, y) < 1.0)
        }
    }

    fn in_hole(&self, x: f64, y: f64) -> bool {
        self.hole
            .is_some_and(|(hx, hy, r)| (x - hx).powi(2) + (y - hy).powi(2) < r * r)
    }

    fn area(&self) -> f64 {
        self.top_area + self.face_area + self.perimeter * 2.0 * self.half_thickness
    }

    fn sample(&self, rng: &mut impl Rng) -> Option<V> {
        let pick = rng.random::<f64>() * self.area();
        let (x0, x1, y0, y1) = self.bounds;
        if pick < self.top_area + self.face_area {
            let top = pick < self.top_area;
            // Rejection in the bounding box keeps the face density uniform.
            for _ in 0..10_000 {
                let x = x0 + rng.random::<f64>() * (x1 - x0);
                let y = y0 + rng.random::<f64>() * (y1 - y0);
                if self.in_region(x, y) && !(top && self.in_hole(x, y)) {
                    let z = if top {
                        self.half_thickness
                    } else {
                        -self.half_thickness
                    };
                    return Some(self.origin + self.rot * V::new(x, y, z));
                }
            }
            return None;
        }
        // Rim: a boundary segment by arc length, then a point on the curve within it.
        let target = rng.random::<f64>() * self.perimeter;
        let i = self
            .rim
            .partition_point(|seg| seg.3 < target)
            .min(self.rim.len() - 1);
        let (k, t0, t1, end) = self.rim[i];
        let start = if i == 0 { 0.0 } else { self.rim[i - 1].3 };
        let f = if end > start {
            (target - start) / (end - start)
        } else {
            0.5
        };
        let e = if k < self.union.len() {
            self.union[k]
        } else {
            self.minus[k - self.union.len()]
        };
        let (x, y) = e.point(t0 + f * (t1 - t0));
        let z = (rng.random::<f64>() * 2.0 - 1.0) * self.half_thickness;
        Some(self.origin + self.rot * V::new(x, y, z))
    }

    fn contains(&self, p: &V) -> bool {
        let l = self.rot.inverse() * (p - self.origin);
        if l.z.abs() >= self.half_thickness - INSIDE_MARGIN {
            return false;
        }
        // Strictly inside the region, away from its boundary.
        let m = INSIDE_MARGIN;
        self.in_region(l.x, l.y)
            && self.in_region(l.x + m, l.y)
            && self.in_region(l.x - m, l.y)
            && self.in_region(l.x, l.y + m)
            && self.in_region(l.x, l.y - m)
    }

    fn distance(&self, p: &V) -> f64 {
        let l = self.rot.inverse() * (p - self.origin);
        let face = (l.z.abs() - self.half_thickness).abs();
        // Rim: the smallest superellipse residual scaled to a length (first-order distance).
        let rim = self
            .union
            .iter()
            .chain(&self.minus)
            .map(|e| {
                let v = e.value(l.x, l.y);
                let h = 1e-6;
                let gx = (e.value(l.x + h, l.y) - e.value(l.x - h, l.y)) / (2.0 * h);
                let gy = (e.value(l.x, l.y + h) - e.value(l.x, l.y - h)) / (2.0 * h);
                (v - 1.0).abs() / (gx * gx + gy * gy).sqrt().max(1e-12)
            })
            .fold(f64::INFINITY, f64::min);
        face.min(rim)
    }
}

/// One part of a shape.
#[derive(Debug, Clone)]
pub enum Part {
    /// A convex hexahedron.
    Hex(Hex),
    /// A surface of revolution.
    Revolution(Revolution),
    /// An extruded 2-D region.
    Plate(Plate),
}

impl Part {
    /// Surface area.
    pub fn area(&self) -> f64 {
        match self {
            Part::Hex(h) => h.area(),
            Part::Revolution(r) => r.area(),
            Part::Plate(p) => p.area(),
        }
    }

    /// A uniform point on the surface (`None`: a rejected draw, try again).
    pub fn sample(&self, rng: &mut impl Rng) -> Option<V> {
        match self {
            Part::Hex(h) => Some(h.sample(rng)),
            Part::Revolution(r) => Some(r.sample(rng)),
            Part::Plate(p) => p.sample(rng),
        }
    }

    /// Whether `p` is strictly inside (farther than [`INSIDE_MARGIN`] from the surface).
    pub fn contains(&self, p: &V) -> bool {
        match self {
            Part::Hex(h) => h.contains(p),
            Part::Revolution(r) => r.contains(p),
            Part::Plate(pl) => pl.contains(p),
        }
    }

    /// Distance from `p` to the surface (exact or first-order near it).
    pub fn distance(&self, p: &V) -> f64 {
        match self {
            Part::Hex(h) => h.distance(p),
            Part::Revolution(r) => r.distance(p),
            Part::Plate(pl) => pl.distance(p),
        }
    }
}

/// Samples `n` points uniformly on the visible surface of the union of `parts`: a part is
/// picked by area, a point drawn on it, and dropped if it lies inside another part. Returns
/// the points and the index of the part each came from.
pub fn sample_union(parts: &[Part], n: usize, rng: &mut impl Rng) -> (Vec<V>, Vec<usize>) {
    let areas: Vec<f64> = parts.iter().map(Part::area).collect();
    let total: f64 = areas.iter().sum();
    let mut points = Vec::with_capacity(n);
    let mut owner = Vec::with_capacity(n);
    let mut tries = 0usize;
    while points.len() < n && tries < 400 * n {
        tries += 1;
        let mut pick = rng.random::<f64>() * total;
        let mut k = parts.len() - 1;
        for (i, a) in areas.iter().enumerate() {
            if pick < *a {
                k = i;
                break;
            }
            pick -= a;
        }
        let Some(p) = parts[k].sample(rng) else {
            continue;
        };
        if parts
            .iter()
            .enumerate()
            .any(|(j, other)| j != k && other.contains(&p))
        {
            continue;
        }
        points.push(p);
        owner.push(k);
    }
    (points, owner)
}
