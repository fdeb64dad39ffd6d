//! How the swarm moves, without any IPC: the library behind the navigator's node and
//! `monitor export`'s flights.
//!
//! - [`swarm`]: the struct-of-arrays state, laid out as it travels;
//! - [`intake`]: the one place non-finite field values are caught;
//! - [`avoidance`]: the stage between the field and the integrator (ORCA-3D or pass-through);
//! - [`orca`]: the RVO2-3D port (see `NOTICE`);
//! - [`step`]: one tick: intake → avoidance → Euler;
//! - [`fly`]: goal-directed formation flight (`navigator fly`);
//! - [`ground`]: take-off from and landing on a ground grid, and flights between formations;
//! - [`transition`]: transition mode's flight from one episode's end to the next X_T.
//!
//! ```no_run
//! use genswarms_common::config::ShowConfig;
//! use genswarms_common::planes::Planes;
//! use genswarms_motion::{step::Stepper, swarm::Swarm};
//! let config = ShowConfig { drones: 2, ..ShowConfig::default() };
//! let mut swarm = Swarm::new(&[0.0, 10.0, 0.0, 0.0, 0.0, 0.0]);
//! let mut stepper = Stepper::new(&config);
//! stepper.begin_episode(&swarm);
//! let field = [1.0, -1.0, 0.0, 0.0, 0.0, 0.0];
//! stepper.step(&mut swarm, Planes::new(&field, 2).expect("3·2 values"));
//! ```

pub mod avoidance;
pub mod fly;
pub mod ground;
pub mod intake;
pub mod orca;
pub mod step;
pub mod swarm;
pub mod transition;
