//! The goal-directed preferred velocity: the gap to the goal, shortened to the speed limit when
//! longer (unit gain, RVO2-3D's `examples/Sphere.cc` rule with a cap). The CFM+ORCA baseline's
//! field (docs/method.md §7.3), `navigator fly` and transition mode (§5.5) all prefer it.

/// `gap` (goal − position), scaled down to length `max_len` when it is longer.
#[inline]
pub fn capped(gap: [f32; 3], max_len: f32) -> [f32; 3] {
    let len = (gap[0] * gap[0] + gap[1] * gap[1] + gap[2] * gap[2]).sqrt();
    if len > max_len {
        gap.map(|c| c * (max_len / len))
    } else {
        gap
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_short_gap_is_kept_and_a_long_one_shortened_to_the_limit() {
        assert_eq!(capped([0.3, 0.4, 0.0], 1.0), [0.3, 0.4, 0.0]);
        let v = capped([3.0, 0.0, 4.0], 2.0);
        assert!((v[0] - 1.2).abs() < 1e-6 && v[1] == 0.0 && (v[2] - 1.6).abs() < 1e-6);
        assert_eq!(capped([0.0; 3], 1.0), [0.0; 3]);
    }
}
