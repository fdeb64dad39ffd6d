//! The fleet link: every control tick of a realtime show, each drone's position and velocity as
//! a MAVLink `SET_POSITION_TARGET_LOCAL_NED` (`mavlink` crate, MAVLink 2), and a 1 Hz
//! `HEARTBEAT` from the controller (docs/realtime.md, "Fleet link").
//!
//! - **Frames.** The show frame (x east, y north, z up, metres) becomes local NED about
//!   `fleet.origin_m`: `(north, east, down) = (y − o_y, x − o_x, −(z − o_z))`, velocities alike.
//! - **Addresses.** Drone `i` is system id `system_id_base + i % drones_per_port`, component 1
//!   (the autopilot), on port `PORT + i / drones_per_port` of the link's host
//!   (`FleetConfig::address_of`).
//! - **Batching.** A tick's messages for one port are packed back to back into datagrams of at
//!   most [`DATAGRAM_BYTES`] (a MAVLink parser reads a datagram as a byte stream, so 21
//!   setpoints share one): 2048 drones are 98 `send_to` calls a tick, not 2048.
//! - **Telemetry.** With `fleet.positions = "telemetry"` the drones' `LOCAL_POSITION_NED`
//!   reports, read from the same socket each tick, replace the navigator's own positions
//!   ([`FleetLink::apply_telemetry`]); a drone silent for `fleet.telemetry_timeout_ms` stays at
//!   its last known position, at rest, an obstacle the others avoid. Bytes that are no valid
//!   MAVLink 2 frame and messages from no drone of the show are ignored and counted.
//! - **Exit.** On the show's end, Ctrl-C or a fault, [`FleetLink::hold`] sends every drone a
//!   position-only setpoint where it is, at rest, three times a period apart, then the stream
//!   stops and each autopilot's own failsafe takes over (PX4 leaves offboard mode 1 s after the
//!   last setpoint; ArduPilot's guided mode holds the last position target).

use std::net::{SocketAddr, UdpSocket};
use std::time::Duration;

use genswarms_common::clock::monotonic_ns;
use genswarms_common::config::FleetConfig;
use genswarms_common::config::fleet::{ned_to_show, show_to_ned, show_velocity_to_ned};
use mavlink::common::{
    HEARTBEAT_DATA, MavAutopilot, MavFrame, MavMessage, MavModeFlag, MavState, MavType,
    PositionTargetTypemask, SET_POSITION_TARGET_LOCAL_NED_DATA,
};
use mavlink::{MavHeader, MavlinkVersion};

/// Largest datagram sent (bytes): within a 1500-byte Ethernet MTU after IP and UDP headers.
pub const DATAGRAM_BYTES: usize = 1400;

/// Position and velocity, no acceleration, no yaw or yaw rate (bits 6–8, 10, 11 set).
pub const POSITION_VELOCITY: u16 = 3520;

/// Position only, at rest: the hold sent on exit (velocity bits 3–5 set as well).
pub const POSITION_ONLY: u16 = 3576;

/// The controller's system id (a ground station's) and component (an onboard computer).
pub const CONTROLLER_SYSTEM: u8 = 255;
/// See [`CONTROLLER_SYSTEM`].
pub const CONTROLLER_COMPONENT: u8 = 191;

/// What the link sent, for the navigator's summary.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct FleetReport {
    /// The link.
    pub link: String,
    /// UDP ports used (from the link's port).
    pub ports: u16,
    /// Setpoints sent (one per drone per tick, and the holds).
    pub setpoints: u64,
    /// Datagrams sent.
    pub datagrams: u64,
    /// Heartbeats sent (per port).
    pub heartbeats: u64,
    /// Datagrams the OS refused (logged once).
    pub send_errors: u64,
    /// Time to encode and send one tick's setpoints (µs): median, 99th percentile, largest.
    pub send_us: [f64; 3],
    /// Position reports taken (telemetry).
    pub reports: u64,
    /// Datagrams with bytes that are no valid MAVLink 2 frame (ignored).
    pub malformed_datagrams: u64,
    /// Valid messages from no drone of the show (another system id or address; ignored).
    pub foreign_messages: u64,
    /// The most drones silent at once (telemetry older than fleet.telemetry_timeout_ms).
    pub max_silent: u32,
    /// Every drone that was silent at some tick, by index.
    pub silent_drones: Vec<usize>,
}

/// A drone's last report, in the show frame.
#[derive(Debug, Clone, Copy)]
struct Report {
    position: [f32; 3],
    at_ns: u64,
}

/// The open link.
#[derive(Debug)]
pub struct FleetLink {
    socket: UdpSocket,
    base: SocketAddr,
    config: FleetConfig,
    sequence: u8,
    started_ns: u64,
    last_heartbeat_ns: Option<u64>,
    buffers: Vec<Vec<u8>>,
    /// Each tick's send time (µs), as the control loop's own figures are kept.
    send_us: hdrhistogram::Histogram<u64>,
    /// The last frame streamed, for the hold on exit.
    last: Vec<f32>,
    /// Each drone's last position report.
    reports: Vec<Option<Report>>,
    /// Whether each drone is silent now, and whether it ever was.
    silent: Vec<bool>,
    ever_silent: Vec<bool>,
    report: FleetReport,
}

impl FleetLink {
    /// Opens the link of `config` for `drones` drones (the config was validated).
    pub fn open(config: &FleetConfig, drones: usize) -> genswarms_common::Result<Self> {
        let base = config.first_address()?;
        let bind = if base.is_ipv4() {
            "0.0.0.0:0"
        } else {
            "[::]:0"
        };
        let io = |e| genswarms_common::Error::Io {
            action: "opening the fleet link's UDP socket",
            path: bind.into(),
            source: e,
        };
        let socket = UdpSocket::bind(bind).map_err(io)?;
        // Reports are read between ticks, never waited for.
        socket.set_nonblocking(true).map_err(io)?;
        let ports = if drones == 0 {
            0
        } else {
            config.address_of(drones - 1).0 + 1
        };
        log::info!(
            "fleet link {}: {drones} drones on {ports} port(s) from {base}, system ids from {}",
            config.link,
            config.system_id_base
        );
        Ok(Self {
            socket,
            base,
            config: config.clone(),
            sequence: 0,
            started_ns: monotonic_ns(),
            last_heartbeat_ns: None,
            buffers: vec![Vec::with_capacity(DATAGRAM_BYTES); usize::from(ports)],
            send_us: hdrhistogram::Histogram::new_with_bounds(1, 60_000_000, 3)
                .expect("valid histogram bounds"),
            last: Vec::new(),
            reports: vec![None; drones],
            silent: vec![false; drones],
            ever_silent: vec![false; drones],
            report: FleetReport {
                link: config.link.clone(),
                ports,
                ..FleetReport::default()
            },
        })
    }

    fn port_addr(&self, offset: u16) -> SocketAddr {
        SocketAddr::new(self.base.ip(), self.base.port() + offset)
    }

    fn header(&mut self) -> MavHeader {
        self.sequence = self.sequence.wrapping_add(1);
        MavHeader {
            system_id: CONTROLLER_SYSTEM,
            component_id: CONTROLLER_COMPONENT,
            sequence: self.sequence,
        }
    }

    fn send(&mut self, port: u16, bytes: &[u8]) {
        let addr = self.port_addr(port);
        let mut sent = self.socket.send_to(bytes, addr);
        // The socket does not block (for the reports): a full send buffer waits a little.
        for _ in 0..100 {
            match &sent {
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                    std::thread::sleep(Duration::from_micros(20));
                    sent = self.socket.send_to(bytes, addr);
                }
                _ => break,
            }
        }
        match sent {
            Ok(_) => self.report.datagrams += 1,
            Err(e) => {
                if self.report.send_errors == 0 {
                    log::warn!("fleet link: a datagram to {addr} was not sent: {e}");
                }
                self.report.send_errors += 1;
            }
        }
    }

    /// Appends one message for `port`, sending its datagram first when it would overflow.
    fn push(&mut self, port: u16, message: &MavMessage) {
        let header = self.header();
        let mut encoded = [0u8; 280];
        let n = {
            let mut w: &mut [u8] = &mut encoded;
            mavlink::write_versioned_msg(&mut w, MavlinkVersion::V2, header, message)
                .expect("a MAVLink 2 frame fits 280 bytes")
        };
        let p = usize::from(port);
        if self.buffers[p].len() + n > DATAGRAM_BYTES {
            let full = std::mem::take(&mut self.buffers[p]);
            self.send(port, &full);
            self.buffers[p] = full;
            self.buffers[p].clear();
        }
        self.buffers[p].extend_from_slice(&encoded[..n]);
    }

    fn flush(&mut self) {
        for port in 0..self.buffers.len() {
            if !self.buffers[port].is_empty() {
                let full = std::mem::take(&mut self.buffers[port]);
                self.send(port as u16, &full);
                self.buffers[port] = full;
                self.buffers[port].clear();
            }
        }
    }

    fn setpoints(&mut self, frame: &[f32], type_mask: u16) {
        let m = frame.len() / 6;
        let time_boot_ms = ((monotonic_ns() - self.started_ns) / 1_000_000) as u32;
        let mask = PositionTargetTypemask::from_bits_truncate(type_mask);
        let at_rest = type_mask == POSITION_ONLY;
        for i in 0..m {
            let p = show_to_ned(
                [frame[i], frame[m + i], frame[2 * m + i]],
                self.config.origin_m,
            );
            let v = if at_rest {
                [0.0; 3]
            } else {
                show_velocity_to_ned([frame[3 * m + i], frame[4 * m + i], frame[5 * m + i]])
            };
            let (port, system) = self.config.address_of(i);
            let msg =
                MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
                    time_boot_ms,
                    target_system: system,
                    target_component: 1,
                    coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
                    type_mask: mask,
                    x: p[0],
                    y: p[1],
                    z: p[2],
                    vx: v[0],
                    vy: v[1],
                    vz: v[2],
                    ..SET_POSITION_TARGET_LOCAL_NED_DATA::default()
                });
            self.push(port, &msg);
        }
        self.report.setpoints += m as u64;
        self.flush();
    }

    /// Streams one tick: every drone's setpoint from `frame` (the state just published: x, y,
    /// z, vx, vy, vz planes, show frame, metres and m/s), and a heartbeat when one is due.
    pub fn tick(&mut self, frame: &[f32]) {
        let start = monotonic_ns();
        if self
            .last_heartbeat_ns
            .is_none_or(|t| start.saturating_sub(t) >= 1_000_000_000)
        {
            self.heartbeat();
            self.last_heartbeat_ns = Some(start);
        }
        self.setpoints(frame, POSITION_VELOCITY);
        let us = (monotonic_ns() - start) / 1000;
        let _ = self.send_us.record(us.max(1));
        self.last.clear();
        self.last.extend_from_slice(frame);
    }

    fn heartbeat(&mut self) {
        let msg = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: MavType::MAV_TYPE_GCS,
            autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
            base_mode: MavModeFlag::empty(),
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        });
        for port in 0..self.buffers.len() as u16 {
            self.push(port, &msg);
        }
        self.flush();
        self.report.heartbeats += 1;
    }

    /// Sends every drone a hold where the last tick put it (position only, at rest), three
    /// times a `period` apart, and ends the stream. Nothing when no tick was streamed.
    pub fn hold(&mut self, period: Duration) {
        if self.last.is_empty() {
            return;
        }
        let frame = std::mem::take(&mut self.last);
        for round in 0..3 {
            if round > 0 {
                std::thread::sleep(period);
            }
            self.setpoints(&frame, POSITION_ONLY);
        }
        log::info!(
            "fleet link: every drone was sent a hold where it is; the stream stops (each \
             autopilot's failsafe takes over)"
        );
    }

    /// Reads every report that has arrived (never waits).
    pub fn poll(&mut self) {
        let mut buf = [0u8; 65536];
        loop {
            let (n, from) = match self.socket.recv_from(&mut buf) {
                Ok(r) => r,
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => return,
                // An ICMP error for an earlier send, or the like: nothing to read.
                Err(_) => continue,
            };
            self.take_datagram(&buf[..n], from);
        }
    }

    fn take_datagram(&mut self, data: &[u8], from: SocketAddr) {
        use mavlink::Message;
        let now = monotonic_ns();
        let offset = from.port().checked_sub(self.base.port());
        let port = match offset {
            Some(o) if from.ip() == self.base.ip() && o < self.report.ports => Some(o),
            _ => None,
        };
        let mut reader = mavlink::peek_reader::PeekReader::new(data);
        let mut framed = 0usize;
        while let Ok(raw) = mavlink::read_v2_raw_message::<MavMessage, _>(&mut reader) {
            framed += raw.raw_bytes().len();
            let Ok(msg) = MavMessage::parse(MavlinkVersion::V2, raw.message_id(), raw.payload())
            else {
                continue;
            };
            let MavMessage::LOCAL_POSITION_NED(p) = msg else {
                continue; // a drone's heartbeat or status: not ours to use
            };
            let index = port.and_then(|o| {
                let id = raw.system_id().checked_sub(self.config.system_id_base)?;
                (u16::from(id) < self.config.drones_per_port).then(|| {
                    usize::from(o) * usize::from(self.config.drones_per_port) + usize::from(id)
                })
            });
            match index {
                Some(i)
                    if i < self.reports.len() && [p.x, p.y, p.z].iter().all(|v| v.is_finite()) =>
                {
                    self.reports[i] = Some(Report {
                        position: ned_to_show([p.x, p.y, p.z], self.config.origin_m),
                        at_ns: now,
                    });
                    self.report.reports += 1;
                }
                _ => self.report.foreign_messages += 1,
            }
        }
        if framed < data.len() {
            if self.report.malformed_datagrams == 0 {
                log::warn!(
                    "fleet link: {} of {} bytes from {from} are no valid MAVLink 2 frame; \
                     ignored (counted in the summary)",
                    data.len() - framed,
                    data.len()
                );
            }
            self.report.malformed_datagrams += 1;
        }
    }

    /// Puts the drones of `frame` (x, y, z, vx, vy, vz planes, show frame) where they last
    /// reported; a silent one (no report for `timeout_ns`, or none yet that long after the
    /// link opened) stays at its last report, or where it was commanded if it never reported.
    /// Returns how many are silent ([`FleetLink::silent`] says which).
    pub fn apply_telemetry(&mut self, frame: &mut [f32], timeout_ns: u64) -> u32 {
        let m = frame.len() / 6;
        let now = monotonic_ns();
        let mut silent = 0u32;
        for i in 0..m.min(self.reports.len()) {
            let quiet = match self.reports[i] {
                Some(r) => now.saturating_sub(r.at_ns) > timeout_ns,
                None => now.saturating_sub(self.started_ns) > timeout_ns,
            };
            if let Some(r) = self.reports[i] {
                for d in 0..3 {
                    frame[d * m + i] = r.position[d];
                }
            }
            if quiet && !self.ever_silent[i] {
                log::warn!(
                    "fleet link: drone {i} is silent: it is kept where it last was, an obstacle"
                );
                self.ever_silent[i] = true;
            }
            self.silent[i] = quiet;
            silent += u32::from(quiet);
        }
        self.report.max_silent = self.report.max_silent.max(silent);
        silent
    }

    /// Whether each drone was silent at the last [`FleetLink::apply_telemetry`].
    pub fn silent(&self) -> &[bool] {
        &self.silent
    }

    /// What the link sent.
    pub fn report(&self) -> FleetReport {
        let mut r = self.report.clone();
        let h = &self.send_us;
        r.send_us = [
            h.value_at_quantile(0.5) as f64,
            h.value_at_quantile(0.99) as f64,
            h.max() as f64,
        ];
        r.silent_drones = (0..self.ever_silent.len())
            .filter(|&i| self.ever_silent[i])
            .collect();
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::peek_reader::PeekReader;

    #[test]
    fn a_tick_is_one_setpoint_per_drone_in_ned_packed_into_datagrams() {
        let rx = UdpSocket::bind("127.0.0.1:0").unwrap();
        rx.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
        let config = FleetConfig {
            link: format!("udpout:{}", rx.local_addr().unwrap()),
            origin_m: [1.0, 2.0, 0.0],
            ..FleetConfig::default()
        };
        let m = 50;
        let mut link = FleetLink::open(&config, m).unwrap();
        // Drone i at (i, 2i, 10) m, moving (0.5, 0, 1) m/s.
        let mut frame = vec![0.0f32; 6 * m];
        for i in 0..m {
            frame[i] = i as f32;
            frame[m + i] = 2.0 * i as f32;
            frame[2 * m + i] = 10.0;
            frame[3 * m + i] = 0.5;
            frame[5 * m + i] = 1.0;
        }
        link.tick(&frame);
        let mut seen = vec![false; m];
        let mut datagrams = 0;
        let mut buf = [0u8; 65536];
        while seen.iter().any(|s| !s) {
            let n = rx.recv(&mut buf).unwrap();
            assert!(n <= DATAGRAM_BYTES);
            datagrams += 1;
            let mut r = PeekReader::new(&buf[..n]);
            while let Ok((h, msg)) = mavlink::read_v2_msg::<MavMessage, _>(&mut r) {
                assert_eq!(h.system_id, CONTROLLER_SYSTEM);
                let MavMessage::SET_POSITION_TARGET_LOCAL_NED(s) = msg else {
                    continue;
                };
                let i = usize::from(s.target_system - 1);
                assert_eq!(s.type_mask.bits(), POSITION_VELOCITY);
                assert_eq!(s.coordinate_frame, MavFrame::MAV_FRAME_LOCAL_NED);
                assert_eq!(
                    [s.x, s.y, s.z],
                    [2.0 * i as f32 - 2.0, i as f32 - 1.0, -10.0]
                );
                assert_eq!([s.vx, s.vy, s.vz], [0.0, 0.5, -1.0]);
                seen[i] = true;
            }
        }
        assert!(datagrams < m, "{datagrams} datagrams for {m} setpoints");
        let r = link.report();
        assert_eq!((r.setpoints, r.heartbeats), (m as u64, 1));
    }
}
