//! What colour each drone shows over show time (`monitor export --lights`): one design for the
//! whole swarm, turned into per-drone colour keys with linear fades between them, written as
//! Skybrush light programs (docs/formats.md §3.4) and as the Blender CSV's colour columns, so
//! that both files light the show alike.

use std::str::FromStr;

use super::skyc::put_varuint;
use genswarms_common::figures::colour_map;

/// White, full brightness.
pub const WHITE: [u8; 3] = [255, 255, 255];

/// Light programs count time in frames of 20 ms (50 fps).
pub const LIGHT_FRAME_MS: u64 = 20;

/// The opcodes the writer uses (§3.4; the checker in `skyc` knows them all).
mod op {
    pub const END: u8 = 0;
    pub const SET_COLOR: u8 = 4;
    pub const FADE_TO_COLOR: u8 = 8;
}

/// How the swarm is lit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LightDesign {
    /// Every drone white for the whole show.
    White,
    /// Every drone one colour for the whole show.
    Solid([u8; 3]),
    /// Each drone coloured by its altitude in the final formation (blue at the bottom, through
    /// cyan, green and yellow, to red at the top), faded in from white over the recorded show
    /// and back to white over the landing: the colours arrive as the shape forms, and give it
    /// depth at night.
    Height,
}

impl FromStr for LightDesign {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "white" => Ok(Self::White),
            "height" => Ok(Self::Height),
            _ => {
                let hex = s.strip_prefix('#').unwrap_or(s);
                let channel = |i: usize| u8::from_str_radix(&hex[i..i + 2], 16).ok();
                let rgb = (hex.len() == 6 && hex.is_ascii())
                    .then(|| Some([channel(0)?, channel(2)?, channel(4)?]))
                    .flatten();
                rgb.map(Self::Solid).ok_or_else(|| {
                    format!(
                        "{s:?}: expected white, height or a colour RRGGBB in hexadecimal \
                         (e.g. ff8800)"
                    )
                })
            }
        }
    }
}

/// The colour map of [`LightDesign::Height`], bottom to top.
const HEIGHT_MAP: [[u8; 3]; 5] = [
    [0, 80, 255],
    [0, 220, 255],
    [0, 255, 100],
    [255, 230, 0],
    [255, 40, 0],
];

/// `a` faded a share `f` ∈ [0, 1] of the way to `b`.
fn mix(a: [u8; 3], b: [u8; 3], f: f64) -> [u8; 3] {
    [0, 1, 2].map(|j| (f64::from(a[j]) + (f64::from(b[j]) - f64::from(a[j])) * f).round() as u8)
}

/// One drone's light: colour keys (show time in ms, colour), the first at 0, with linear
/// fades between consecutive keys; after the last key the colour holds.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Light {
    /// The keys, in time order.
    pub keys: Vec<(u64, [u8; 3])>,
}

impl Light {
    /// The colour at `t_ms`.
    pub fn at(&self, t_ms: u64) -> [u8; 3] {
        let next = self.keys.partition_point(|&(t, _)| t <= t_ms);
        match (next.checked_sub(1), self.keys.get(next)) {
            (Some(i), Some(&(t1, c1))) => {
                let (t0, c0) = self.keys[i];
                mix(c0, c1, (t_ms - t0) as f64 / (t1 - t0) as f64)
            }
            (Some(i), None) => self.keys[i].1,
            (None, _) => self.keys.first().map_or(WHITE, |k| k.1),
        }
    }

    /// The Skybrush light program: SET_COLOR for the first key, FADE_TO_COLOR to each next
    /// (its duration in whole 20 ms frames, rounded at the keys' times so that the rounding
    /// does not add up), END; one SET_COLOR for a light that never changes.
    pub fn bytecode(&self) -> Vec<u8> {
        let frame = |t: u64| (t + LIGHT_FRAME_MS / 2) / LIGHT_FRAME_MS;
        let (t0, c0) = self.keys.first().copied().unwrap_or((0, WHITE));
        let end = self.keys.last().map_or(0, |k| k.0);
        let mut code = vec![op::SET_COLOR, c0[0], c0[1], c0[2]];
        if self.keys.iter().all(|k| k.1 == c0) {
            put_varuint(&mut code, frame(end) - frame(t0));
        } else {
            put_varuint(&mut code, 0);
            for w in self.keys.windows(2) {
                let ((ta, _), (tb, c)) = (w[0], w[1]);
                code.extend([op::FADE_TO_COLOR, c[0], c[1], c[2]]);
                put_varuint(&mut code, frame(tb) - frame(ta));
            }
        }
        code.push(op::END);
        code
    }
}

/// One shape of a show, as lit: when its recorded show starts and ends, when its hold ends
/// (ms; the show's end when there is none), and its formation (m), whose altitudes colour
/// [`LightDesign::Height`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shape<'a> {
    /// The recorded show's start (the end of the take-off or transition before it, or 0).
    pub start_ms: u64,
    /// The recorded show's end: the shape is formed.
    pub lit_ms: u64,
    /// The end of its hold.
    pub until_ms: u64,
    /// Its formation, one position per drone.
    pub formation: &'a [[f64; 3]],
}

/// Every drone's light under `design`, for a show of `shapes` that ends at `end_ms`. With
/// [`LightDesign::Height`] each drone fades from white to its colour in a shape over that
/// shape's recorded show, keeps it through the hold, and fades back to white over what follows
/// (a transition, a landing), or keeps it to the end.
pub fn design(design: LightDesign, shapes: &[Shape<'_>], end_ms: u64) -> Vec<Light> {
    let drones = shapes.first().map_or(0, |s| s.formation.len());
    let solid = |c| Light {
        keys: vec![(0, c), (end_ms, c)],
    };
    match design {
        LightDesign::White => vec![solid(WHITE); drones],
        LightDesign::Solid(c) => vec![solid(c); drones],
        LightDesign::Height => {
            let colours: Vec<Vec<[u8; 3]>> = shapes
                .iter()
                .map(|s| {
                    let z = s.formation.iter().map(|p| p[2]);
                    let lo = z.clone().fold(f64::INFINITY, f64::min);
                    let hi = z.fold(f64::NEG_INFINITY, f64::max);
                    let span = (hi - lo).max(1e-9);
                    s.formation
                        .iter()
                        .map(|p| colour_map(&HEIGHT_MAP, (p[2] - lo) / span))
                        .collect()
                })
                .collect();
            (0..drones)
                .map(|i| {
                    let mut keys = vec![(0, WHITE)];
                    for (s, c) in shapes.iter().zip(&colours) {
                        let now = keys.last().map_or(0, |k| k.0);
                        if s.start_ms > now {
                            keys.push((s.start_ms, WHITE));
                        }
                        let lit = s.lit_ms.max(s.start_ms.max(now) + 1);
                        keys.push((lit, c[i]));
                        if s.until_ms > lit {
                            keys.push((s.until_ms, c[i]));
                        }
                    }
                    if end_ms > keys.last().map_or(0, |k| k.0) {
                        keys.push((end_ms, WHITE));
                    }
                    Light { keys }
                })
                .collect()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::export::skyc::parse_light;

    #[test]
    fn designs_parse_from_their_names_and_hex_colours() {
        assert_eq!("white".parse(), Ok(LightDesign::White));
        assert_eq!("height".parse(), Ok(LightDesign::Height));
        assert_eq!("ff8800".parse(), Ok(LightDesign::Solid([255, 136, 0])));
        assert_eq!("#00FF7f".parse(), Ok(LightDesign::Solid([0, 255, 127])));
        for bad in ["", "red", "ff88", "gg8800", "ff88001", "ff88é"] {
            let e = bad.parse::<LightDesign>().unwrap_err();
            assert!(e.contains(&format!("{bad:?}")), "{e}");
        }
    }

    #[test]
    fn a_light_fades_linearly_between_its_keys_and_holds_after_the_last() {
        let l = Light {
            keys: vec![
                (0, WHITE),
                (1000, WHITE),
                (3000, [255, 0, 55]),
                (4000, WHITE),
            ],
        };
        assert_eq!(l.at(0), WHITE);
        assert_eq!(l.at(999), WHITE);
        assert_eq!(l.at(2000), [255, 128, 155]);
        assert_eq!(l.at(3000), [255, 0, 55]);
        assert_eq!(l.at(9000), WHITE);
        // SET_COLOR white for 0 frames, then a fade per key: 0, 50, 100 and 50 frames of 20 ms.
        let code = l.bytecode();
        assert_eq!(
            code,
            [
                4, 255, 255, 255, 0, //
                8, 255, 255, 255, 50, //
                8, 255, 0, 55, 100, //
                8, 255, 255, 255, 50, //
                0
            ]
        );
        assert_eq!(parse_light(&code), Ok(4));
        // A light that never changes is one SET_COLOR (docs/formats.md §3.4).
        let solid = Light {
            keys: vec![(0, [1, 2, 3]), (10_000, [1, 2, 3])],
        };
        assert_eq!(solid.bytecode(), [4, 1, 2, 3, 0xF4, 0x03, 0]);
    }

    #[test]
    fn frames_round_at_the_keys_so_that_fades_do_not_drift() {
        // Three fades of 1010 ms: 50.5 frames each; rounded at the keys they add up to the
        // 152 frames of 3030 ms, where rounding each fade would give 153.
        let l = Light {
            keys: vec![
                (0, WHITE),
                (1010, [0, 0, 0]),
                (2020, WHITE),
                (3030, [0, 0, 0]),
            ],
        };
        let code = l.bytecode();
        let frames: u64 = [9usize, 14, 19].iter().map(|&at| u64::from(code[at])).sum();
        assert_eq!(frames, 152, "{code:?}");
    }

    #[test]
    fn the_height_design_colours_the_final_formation_bottom_blue_top_red() {
        let formation = [[0.0, 0.0, 10.0], [0.0, 0.0, 30.0], [0.0, 0.0, 20.0]];
        let shape = Shape {
            start_ms: 100_000,
            lit_ms: 160_000,
            until_ms: 160_000,
            formation: &formation,
        };
        let lights = design(LightDesign::Height, &[shape], 220_000);
        assert_eq!(lights[0].at(160_000), HEIGHT_MAP[0]);
        assert_eq!(lights[1].at(160_000), HEIGHT_MAP[4]);
        assert_eq!(lights[2].at(160_000), HEIGHT_MAP[2]);
        for l in &lights {
            assert_eq!(l.at(50_000), WHITE, "white through the take-off");
            assert_eq!(l.at(220_000), WHITE, "white again on the ground");
        }
        // Without flights the colour fades in from frame 0 and holds at the end.
        let bare = Shape {
            start_ms: 0,
            lit_ms: 60_000,
            until_ms: 60_000,
            formation: &formation,
        };
        let lights = design(LightDesign::Height, &[bare], 60_000);
        assert_eq!(lights[1].keys, [(0, WHITE), (60_000, HEIGHT_MAP[4])]);
        // A hold keeps the colours until the landing, which fades them back to white.
        let held = Shape {
            until_ms: 180_000,
            ..shape
        };
        let held = design(LightDesign::Height, &[held], 220_000);
        assert_eq!(held[1].at(180_000), HEIGHT_MAP[4]);
        assert_eq!(held[1].at(220_000), WHITE);
        assert_eq!(
            held[1].keys,
            [
                (0, WHITE),
                (100_000, WHITE),
                (160_000, HEIGHT_MAP[4]),
                (180_000, HEIGHT_MAP[4]),
                (220_000, WHITE)
            ]
        );
        // A second shape, upside down: back to white over the transition, then the drone's
        // colour in the second shape.
        let flipped = [[0.0, 0.0, 30.0], [0.0, 0.0, 10.0], [0.0, 0.0, 20.0]];
        let second = Shape {
            start_ms: 200_000,
            lit_ms: 260_000,
            until_ms: 270_000,
            formation: &flipped,
        };
        let two = design(LightDesign::Height, &[shape, second], 300_000);
        assert_eq!(two[1].at(160_000), HEIGHT_MAP[4]);
        assert_eq!(two[1].at(200_000), WHITE);
        assert_eq!(two[1].at(265_000), HEIGHT_MAP[0]);
        assert_eq!(two[1].at(300_000), WHITE);
        let white = design(LightDesign::White, &[bare], 60_000);
        assert_eq!(white[0].bytecode(), [4, 255, 255, 255, 0xB8, 0x17, 0]);
    }
}
