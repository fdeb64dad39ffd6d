//! Plane views over a frame's `[f32]` payload.
//!
//! A frame of n drones stores each coordinate as one contiguous plane: `x[0..n], y[0..n],
//! z[0..n]` (and, for the state, the velocity planes after them). Hot loops then read shared
//! memory as three plain slices that the compiler can vectorise. [`Planes::new`] checks the
//! length once, so nothing downstream trusts a header's `n` unchecked.

/// Read-only x, y, z planes of n points.
#[derive(Debug, Clone, Copy)]
pub struct Planes<'a> {
    /// x coordinates.
    pub x: &'a [f32],
    /// y coordinates.
    pub y: &'a [f32],
    /// z coordinates.
    pub z: &'a [f32],
}

/// Mutable x, y, z planes of n points.
#[derive(Debug)]
pub struct PlanesMut<'a> {
    /// x coordinates.
    pub x: &'a mut [f32],
    /// y coordinates.
    pub y: &'a mut [f32],
    /// z coordinates.
    pub z: &'a mut [f32],
}

impl<'a> Planes<'a> {
    /// Splits `data` (exactly 3·n values) into planes; `None` when the length is not 3·n.
    pub fn new(data: &'a [f32], n: usize) -> Option<Self> {
        if data.len() != 3 * n {
            return None;
        }
        let (x, rest) = data.split_at(n);
        let (y, z) = rest.split_at(n);
        Some(Self { x, y, z })
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// Whether there are no points.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Point i as an array.
    pub fn point(&self, i: usize) -> [f32; 3] {
        [self.x[i], self.y[i], self.z[i]]
    }
}

impl<'a> PlanesMut<'a> {
    /// Splits `data` (exactly 3·n values) into mutable planes; `None` on a length mismatch.
    pub fn new(data: &'a mut [f32], n: usize) -> Option<Self> {
        if data.len() != 3 * n {
            return None;
        }
        let (x, rest) = data.split_at_mut(n);
        let (y, z) = rest.split_at_mut(n);
        Some(Self { x, y, z })
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// Whether there are no points.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// A read-only view of the same planes.
    pub fn as_planes(&self) -> Planes<'_> {
        Planes {
            x: self.x,
            y: self.y,
            z: self.z,
        }
    }
}

/// Converts `[x, y, z]` points into planes (3·n values).
pub fn to_planes(points: &[[f32; 3]]) -> Vec<f32> {
    let n = points.len();
    let mut out = vec![0.0; 3 * n];
    for (i, p) in points.iter().enumerate() {
        out[i] = p[0];
        out[n + i] = p[1];
        out[2 * n + i] = p[2];
    }
    out
}

/// Converts planes (3·n values) into `[x, y, z]` points.
pub fn from_planes(p: Planes<'_>) -> Vec<[f32; 3]> {
    (0..p.len()).map(|i| p.point(i)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn planes_reject_a_payload_whose_length_disagrees_with_n() {
        let data = [0.0f32; 9];
        assert!(Planes::new(&data, 3).is_some());
        assert!(Planes::new(&data, 2).is_none());
        assert!(Planes::new(&data, 4).is_none());
    }

    #[test]
    fn planes_round_trip_points() {
        let pts = vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]];
        let flat = to_planes(&pts);
        assert_eq!(flat, vec![1.0, 4.0, 2.0, 5.0, 3.0, 6.0]);
        let p = Planes::new(&flat, 2).unwrap();
        assert_eq!(from_planes(p), pts);
    }
}
