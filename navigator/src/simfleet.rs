//! A simulated fleet on the link of a show's `[fleet]` section (`navigator sim-fleet`,
//! `generator show --realtime --fleet sim`), so the whole loop runs without drones.
//!
//! Each drone appears where its first setpoint puts it, then every `1/rate` s heads for
//! `v_sp + (p_sp − p) / tau` (a first-order lag on the position, the setpoint's velocity fed
//! forward), its velocity changing by at most 4 m/s² and held to 10 m/s horizontally and
//! 2 m/s vertically (the real-show limits, docs/formats.md §6), and reports
//! `LOCAL_POSITION_NED` from its own system id to the address its setpoints came from.
//! `loss` drops that share of the setpoints and of the reports; `noise_m` adds Gaussian noise
//! to the reported positions.

use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use genswarms_common::config::FleetConfig;
use mavlink::common::{LOCAL_POSITION_NED_DATA, MavMessage};
use mavlink::{MavHeader, MavlinkVersion};
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, Normal};

use crate::fleet::DATAGRAM_BYTES;

/// Real-show limits the simulated drones keep (docs/formats.md §6).
const MAX_HORIZONTAL: f32 = 10.0;
const MAX_VERTICAL: f32 = 2.0;
const MAX_ACCEL: f32 = 4.0;

/// How the simulated drones behave.
#[derive(Debug, Clone)]
pub struct SimOptions {
    /// Lag of the position tracking (s).
    pub tau: f32,
    /// Share of setpoints and of reports lost (0..1).
    pub loss: f32,
    /// Standard deviation of the reported positions' noise (m).
    pub noise_m: f32,
    /// Steps and reports per second.
    pub rate_hz: f32,
    /// Seed of the loss and the noise.
    pub seed: u64,
    /// Stop this long after the last setpoint (once one came).
    pub quiet: Duration,
}

/// What the fleet did.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct SimReport {
    /// Drones that received a setpoint.
    pub drones: usize,
    /// Setpoints taken (after the loss).
    pub setpoints: u64,
    /// Reports sent (after the loss).
    pub reports: u64,
    /// The largest distance of a drone from its setpoint over the run (m).
    pub max_tracking_error_m: f32,
}

#[derive(Debug, Clone, Copy, Default)]
struct Drone {
    p: [f32; 3],
    v: [f32; 3],
    sp: [f32; 3],
    vsp: [f32; 3],
    live: bool,
}

impl Drone {
    fn step(&mut self, dt: f32, tau: f32) -> f32 {
        let want: [f32; 3] = std::array::from_fn(|d| self.vsp[d] + (self.sp[d] - self.p[d]) / tau);
        let mut dv: [f32; 3] = std::array::from_fn(|d| want[d] - self.v[d]);
        let n = dv.iter().map(|x| x * x).sum::<f32>().sqrt();
        if n > MAX_ACCEL * dt {
            dv.iter_mut().for_each(|x| *x *= MAX_ACCEL * dt / n);
        }
        let mut v: [f32; 3] = std::array::from_fn(|d| self.v[d] + dv[d]);
        let h = v[0].hypot(v[1]);
        if h > MAX_HORIZONTAL {
            v[0] *= MAX_HORIZONTAL / h;
            v[1] *= MAX_HORIZONTAL / h;
        }
        v[2] = v[2].clamp(-MAX_VERTICAL, MAX_VERTICAL);
        self.v = v;
        for (p, v) in self.p.iter_mut().zip(v) {
            *p += v * dt;
        }
        (0..3)
            .map(|d| (self.p[d] - self.sp[d]).powi(2))
            .sum::<f32>()
            .sqrt()
    }
}

/// Runs the fleet of `drones` drones on `config`'s link until `stop()` or `opts.quiet` after
/// the last setpoint.
pub fn run(
    config: &FleetConfig,
    drones: usize,
    opts: &SimOptions,
    stop: impl Fn() -> bool,
) -> genswarms_common::Result<SimReport> {
    let base = config.first_address()?;
    let ports = if drones == 0 {
        0
    } else {
        config.address_of(drones - 1).0 + 1
    };
    let mut sockets = Vec::new();
    for k in 0..ports {
        let addr = SocketAddr::new(base.ip(), base.port() + k);
        let io = |e| genswarms_common::Error::Io {
            action: "binding the simulated fleet's port",
            path: addr.to_string().into(),
            source: e,
        };
        let s = UdpSocket::bind(addr).map_err(io)?;
        s.set_nonblocking(true).map_err(io)?;
        sockets.push(s);
    }
    log::info!(
        "simulated fleet: {drones} drones on {ports} port(s) from {base}, lag {} s, loss {} %",
        opts.tau,
        opts.loss * 100.0
    );
    let per = usize::from(config.drones_per_port.max(1));
    let mut fleet = vec![Drone::default(); drones];
    let mut controller: Vec<Option<SocketAddr>> = vec![None; sockets.len()];
    let mut sequences = vec![0u8; drones];
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    let noise = Normal::new(0.0f32, opts.noise_m.max(0.0)).expect("a finite deviation");
    let dt = 1.0 / opts.rate_hz;
    let period = Duration::from_secs_f32(dt);
    let started = Instant::now();
    let mut last_setpoint: Option<Instant> = None;
    let mut next = Instant::now();
    let mut report = SimReport::default();
    let mut buf = vec![0u8; 65536];
    while !stop() && last_setpoint.is_none_or(|t| t.elapsed() < opts.quiet) {
        // Setpoints.
        for (k, s) in sockets.iter().enumerate() {
            while let Ok((n, from)) = s.recv_from(&mut buf) {
                controller[k] = Some(from);
                let mut r = mavlink::peek_reader::PeekReader::new(&buf[..n]);
                while let Ok((_, msg)) = mavlink::read_v2_msg::<MavMessage, _>(&mut r) {
                    let MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp) = msg else {
                        continue;
                    };
                    let Some(id) = sp.target_system.checked_sub(config.system_id_base) else {
                        continue;
                    };
                    let i = k * per + usize::from(id);
                    if i >= drones || rng.random::<f32>() < opts.loss {
                        continue;
                    }
                    let d = &mut fleet[i];
                    d.sp = [sp.x, sp.y, sp.z];
                    d.vsp = [sp.vx, sp.vy, sp.vz];
                    if !d.live {
                        d.p = d.sp;
                        d.live = true;
                        report.drones += 1;
                    }
                    report.setpoints += 1;
                    last_setpoint = Some(Instant::now());
                }
            }
        }
        // A step, and the reports.
        let now = Instant::now();
        if now < next {
            std::thread::sleep((next - now).min(Duration::from_millis(2)));
            continue;
        }
        next += period;
        let time_boot_ms = started.elapsed().as_millis() as u32;
        for k in 0..sockets.len() {
            let mut datagram = Vec::with_capacity(DATAGRAM_BYTES);
            for i in k * per..((k + 1) * per).min(drones) {
                if !fleet[i].live {
                    continue;
                }
                let err = fleet[i].step(dt, opts.tau);
                report.max_tracking_error_m = report.max_tracking_error_m.max(err);
                if rng.random::<f32>() < opts.loss {
                    continue;
                }
                let Some(to) = controller[k] else { continue };
                let d = fleet[i];
                let p: [f32; 3] = std::array::from_fn(|c| d.p[c] + noise.sample(&mut rng));
                sequences[i] = sequences[i].wrapping_add(1);
                let header = MavHeader {
                    system_id: config.system_id_base + (i % per) as u8,
                    component_id: 1,
                    sequence: sequences[i],
                };
                let msg = MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
                    time_boot_ms,
                    x: p[0],
                    y: p[1],
                    z: p[2],
                    vx: d.v[0],
                    vy: d.v[1],
                    vz: d.v[2],
                });
                let mut frame = [0u8; 280];
                let n = {
                    let mut w: &mut [u8] = &mut frame;
                    mavlink::write_versioned_msg(&mut w, MavlinkVersion::V2, header, &msg)
                        .expect("a MAVLink 2 frame fits 280 bytes")
                };
                if datagram.len() + n > DATAGRAM_BYTES {
                    let _ = sockets[k].send_to(&datagram, to);
                    datagram.clear();
                }
                datagram.extend_from_slice(&frame[..n]);
                report.reports += 1;
            }
            if let (Some(to), false) = (controller[k], datagram.is_empty()) {
                let _ = sockets[k].send_to(&datagram, to);
            }
        }
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_drone_follows_its_setpoint_with_the_lag_and_the_limits() {
        let mut d = Drone {
            sp: [10.0, 0.0, -20.0],
            live: true,
            ..Drone::default()
        };
        let mut worst_vertical: f32 = 0.0;
        for _ in 0..50 * 30 {
            d.step(0.02, 0.3);
            worst_vertical = worst_vertical.max(d.v[2].abs());
        }
        // 30 s: there, having climbed 20 m at no more than 2 m/s.
        assert!((0..3).all(|k| (d.p[k] - d.sp[k]).abs() < 0.01), "{:?}", d.p);
        assert!(worst_vertical <= MAX_VERTICAL + 1e-6);
    }
}
