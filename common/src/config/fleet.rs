//! `[fleet]`: where a realtime show's setpoints go. With a link, the navigator streams every
//! drone's position and velocity over MAVLink each control tick (`navigator/src/fleet/`,
//! docs/realtime.md, "Fleet link"). Off by default: a show with no link flies only on
//! this machine.
//!
//! A MAVLink network names at most 254 vehicles by system id (255 is a ground station's), so
//! the drones are served in blocks: drone `i` is system id `system_id_base + i %
//! drones_per_port` on port `PORT + i / drones_per_port` of the link's host.
//!
//! The section is left out of the config text while it is at its defaults.

use std::net::SocketAddr;

use serde::{Deserialize, Serialize};

use super::bad;
use crate::error::Result;

/// Fleet settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FleetConfig {
    /// The MAVLink link: `udpout:HOST:PORT` (setpoints sent to HOST, ports from PORT), or
    /// empty for none (`generator show --fleet`).
    pub link: String,
    /// The show frame's point (x east, y north, z up, metres) that is the drones' local NED
    /// origin: setpoints are `(north, east, down) = (y − o_y, x − o_x, −(z − o_z))`.
    pub origin_m: [f32; 3],
    /// System id of the first drone of each port.
    pub system_id_base: u8,
    /// Drones served per UDP port (one MAVLink network of system ids each).
    pub drones_per_port: u16,
    /// Which positions the show flies on: `commanded` (the navigator's own integration) or
    /// `telemetry` (the `LOCAL_POSITION_NED` the drones report, so ORCA and the model see
    /// where they really are).
    pub positions: FleetPositions,
    /// A drone whose last report is older than this (ms) is silent: it is kept at its last
    /// known position, at rest, as an obstacle the others avoid, and counted.
    pub telemetry_timeout_ms: u32,
}

/// Which positions a show with a fleet link flies on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum FleetPositions {
    /// The navigator's own integration.
    #[default]
    Commanded,
    /// The drones' reports.
    Telemetry,
}

impl Default for FleetConfig {
    fn default() -> Self {
        Self {
            link: String::new(),
            origin_m: [0.0; 3],
            system_id_base: 1,
            drones_per_port: 250,
            positions: FleetPositions::Commanded,
            telemetry_timeout_ms: 500,
        }
    }
}

impl FleetConfig {
    /// Whether the section says nothing a default one would not.
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// Whether setpoints are streamed.
    pub fn enabled(&self) -> bool {
        !self.link.is_empty()
    }

    /// Whether the show flies on the drones' reported positions.
    pub fn telemetry(&self) -> bool {
        self.enabled() && self.positions == FleetPositions::Telemetry
    }

    /// The address of the link's first port (`udpout:HOST:PORT`), resolved.
    pub fn first_address(&self) -> Result<SocketAddr> {
        use std::net::ToSocketAddrs;
        let target = self.link.strip_prefix("udpout:").ok_or_else(|| {
            bad(
                "fleet.link",
                &self.link,
                "must be udpout:HOST:PORT (MAVLink over UDP to the drones' network)",
            )
        })?;
        target
            .to_socket_addrs()
            .ok()
            .and_then(|mut a| a.next())
            .ok_or_else(|| bad("fleet.link", &self.link, "names no reachable HOST:PORT"))
    }

    /// Drone `i`'s port offset and system id.
    pub fn address_of(&self, i: usize) -> (u16, u8) {
        let per = usize::from(self.drones_per_port.max(1));
        ((i / per) as u16, self.system_id_base + (i % per) as u8)
    }

    /// Checks the section for a show of `drones` drones.
    pub fn validate(&self, drones: u32) -> Result<()> {
        if !self.enabled() {
            if self.positions == FleetPositions::Telemetry {
                return Err(bad(
                    "fleet.positions",
                    "telemetry",
                    "needs fleet.link: telemetry comes back on the link",
                ));
            }
            return Ok(());
        }
        if self.telemetry_timeout_ms == 0 || self.telemetry_timeout_ms > 60_000 {
            return Err(bad(
                "fleet.telemetry_timeout_ms",
                self.telemetry_timeout_ms,
                "must be in 1..=60000 (ms)",
            ));
        }
        for (i, v) in self.origin_m.iter().enumerate() {
            if !v.is_finite() || v.abs() > 1e6 {
                return Err(bad(
                    [
                        "fleet.origin_m[0]",
                        "fleet.origin_m[1]",
                        "fleet.origin_m[2]",
                    ][i],
                    v,
                    "must be a finite coordinate within 1000 km",
                ));
            }
        }
        if self.system_id_base == 0 {
            return Err(bad(
                "fleet.system_id_base",
                0,
                "must be 1 or more (system id 0 is MAVLink's broadcast)",
            ));
        }
        if self.drones_per_port == 0
            || u32::from(self.system_id_base) + u32::from(self.drones_per_port) - 1 > 254
        {
            return Err(bad(
                "fleet.drones_per_port",
                self.drones_per_port,
                "must be 1 or more, with system_id_base + drones_per_port − 1 ≤ 254 (255 is \
                 the controller's own system id)",
            ));
        }
        let addr = self.first_address()?;
        let ports = drones.div_ceil(u32::from(self.drones_per_port));
        if u32::from(addr.port()) + ports.saturating_sub(1) > 65_535 || addr.port() == 0 {
            return Err(bad(
                "fleet.link",
                &self.link,
                "needs a port from 1 with room for one port per drones_per_port drones after it",
            ));
        }
        Ok(())
    }
}

/// Show frame (x east, y north, z up) → local NED (north, east, down) about `origin`.
pub fn show_to_ned(p: [f32; 3], origin: [f32; 3]) -> [f32; 3] {
    [p[1] - origin[1], p[0] - origin[0], -(p[2] - origin[2])]
}

/// A velocity in the show frame → local NED (no origin).
pub fn show_velocity_to_ned(v: [f32; 3]) -> [f32; 3] {
    [v[1], v[0], -v[2]]
}

/// Local NED about `origin` → the show frame (the inverse of [`show_to_ned`]).
pub fn ned_to_show(n: [f32; 3], origin: [f32; 3]) -> [f32; 3] {
    [n[1] + origin[0], n[0] + origin[1], origin[2] - n[2]]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ned_is_north_east_down_about_the_origin_and_inverts() {
        // 3 m east, 4 m north, 10 m up of an origin at (1, 2, 0.5).
        let o = [1.0, 2.0, 0.5];
        let n = show_to_ned([4.0, 6.0, 10.5], o);
        assert_eq!(n, [4.0, 3.0, -10.0]);
        assert_eq!(ned_to_show(n, o), [4.0, 6.0, 10.5]);
        // Climbing is a negative down speed; east is NED's y.
        assert_eq!(show_velocity_to_ned([1.0, 0.0, 2.0]), [0.0, 1.0, -2.0]);
    }

    #[test]
    fn drones_are_served_in_blocks_of_ports_and_bad_links_are_refused() {
        let f = FleetConfig {
            link: "udpout:127.0.0.1:14550".into(),
            ..FleetConfig::default()
        };
        f.validate(2048).unwrap();
        assert_eq!(f.address_of(0), (0, 1));
        assert_eq!(f.address_of(249), (0, 250));
        assert_eq!(f.address_of(250), (1, 1));
        for (link, key) in [
            ("tcp:1.2.3.4:5", "fleet.link"),
            ("udpout:127.0.0.1:65535", "fleet.link"),
        ] {
            let bad = FleetConfig {
                link: link.into(),
                ..FleetConfig::default()
            };
            assert!(bad.validate(2048).unwrap_err().to_string().contains(key));
        }
        let too_many = FleetConfig {
            drones_per_port: 255,
            ..f.clone()
        };
        assert!(
            too_many
                .validate(10)
                .unwrap_err()
                .to_string()
                .contains("fleet.drones_per_port")
        );
    }
}
