//! The small 3-vector arithmetic of RVO2-3D (`src/Vector3.cc`), in f32 and in the same order
//! of operations, so results match the C++ library to the last bit where the algorithm does.
//!
//! Ported from RVO2-3D (Copyright 2008 University of North Carolina at Chapel Hill,
//! Apache-2.0; see NOTICE).

/// A 3-vector.
pub type V3 = [f32; 3];

/// Dot product (`Vector3::operator*(const Vector3&)`).
#[inline(always)]
pub fn dot(a: V3, b: V3) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Squared length.
#[inline(always)]
pub fn abs_sq(a: V3) -> f32 {
    dot(a, a)
}

/// Length.
#[inline(always)]
pub fn abs(a: V3) -> f32 {
    abs_sq(a).sqrt()
}

/// Cross product.
#[inline(always)]
pub fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// a + b.
#[inline(always)]
pub fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// a − b.
#[inline(always)]
pub fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// s · a.
#[inline(always)]
pub fn scale(s: f32, a: V3) -> V3 {
    [s * a[0], s * a[1], s * a[2]]
}

/// a / s, as RVO2-3D computes it: multiplication by the reciprocal.
#[inline(always)]
pub fn div(a: V3, s: f32) -> V3 {
    let inv = 1.0 / s;
    [a[0] * inv, a[1] * inv, a[2] * inv]
}

/// a / |a|.
#[inline(always)]
pub fn normalize(a: V3) -> V3 {
    div(a, abs(a))
}
