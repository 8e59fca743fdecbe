//! Live mode of radloc (`radloc online`): a real robot drives the same
//! survey engine as the simulator, one measurement at a time, over a
//! JSON-lines protocol on stdin/stdout or TCP (interface.md, "Online
//! mode"; docs/online.md for robot integrators).
//!
//! * [`protocol`]: the request and reply lines.
//! * [`gate`]: which measurements a session uses (the rate's sign and size,
//!   time order and gaps, the region).
//! * [`session`]: one live survey: a line in, a reply out, deterministic.
//! * [`recovery`]: the command back into the region for a robot outside it.
//! * [`record`]: recording every line and replaying a record to resume.
//! * [`input`]: the measurements of `radloc localize`, from a CSV or a
//!   record, screened and counted.
//! * [`server`]: the stdin/stdout and TCP drivers.
//! * [`robot`]: a simulated robot that plays the other end over a socket.
//!
//! ```
//! use radloc_core::Scenario;
//! use radloc_online::session::{Handled, Session};
//! use radloc_planner::active::ActivePlanner;
//!
//! let s = Scenario::load(None, &["filter.particles=500".into()]).unwrap();
//! let mut session = Session::new(&s, 1, Box::new(ActivePlanner::new()));
//! let r = session.handle_line(r#"{"t": 0.0, "x": 5.0, "y": 5.0, "heading": 0.5, "cps": 520.0}"#);
//! assert_eq!(r.handled, Handled::Stepped);
//! assert!(r.line.starts_with(r#"{"type":"command","t":0.0,"iteration":1,"command":{"#));
//! let r = session.handle_line(r#"{"t": -1.0, "x": 5.0, "y": 5.0, "heading": 0.5, "cps": 520.0}"#);
//! assert_eq!(r.handled, Handled::Rejected);
//! assert_eq!(session.iterations(), 1);
//! ```

pub mod gate;
pub mod input;
pub mod protocol;
pub mod record;
pub mod recovery;
pub mod robot;
pub mod server;
pub mod session;

pub use input::{Input, read_input, read_measurements_any, read_record_measurements};
pub use protocol::{Reply, Request};
pub use robot::{Link, SimRobot, StreamLink, TcpLink};
pub use server::{End, Server, ServerEvent};
pub use session::Session;
