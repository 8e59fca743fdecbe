//! Which measurements a session uses: the checks that depend on the
//! session rather than on the line alone (the count rate's sign, the time
//! order, the region). The same gate decides what a live session feeds to
//! the engine and what [`read_record_measurements`](crate::record::read_record_measurements)
//! hands to `radloc localize`, so both see the same measurements.

use crate::protocol::ProtocolError;
use radloc_core::geometry::Region;
use radloc_core::measurement::Measurement;

/// What to do with a well-formed measurement.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// Use it.
    Accept,
    /// The last measurement used, sent again (a retransmission after a lost
    /// reply): answer with the same reply, change nothing.
    Repeat,
    /// Its pose is outside the free region (outside the boundary or inside
    /// an obstacle, boundary points included): not used; the reply carries
    /// this warning and a command back inside.
    Outside(String),
}

/// The session's side of the checks: the last measurement used.
#[derive(Debug, Clone, Default)]
pub struct Gate {
    last: Option<Measurement>,
}

impl Gate {
    pub fn new() -> Self {
        Self::default()
    }

    /// The last measurement used.
    pub fn last(&self) -> Option<&Measurement> {
        self.last.as_ref()
    }

    /// Checks `z` against the session; an error means the line is refused
    /// and changes nothing. Checked in this order: the rate is not negative;
    /// the time is after the last used measurement's (the same time with
    /// the same values is a [`Verdict::Repeat`]); the pose is free.
    pub fn check(&self, region: &Region, z: &Measurement) -> Result<Verdict, ProtocolError> {
        if z.cps < 0.0 {
            return Err(ProtocolError(format!(
                "negative count rate: cps = {} (a rate is never below 0)",
                z.cps
            )));
        }
        if let Some(last) = &self.last {
            if z.t < last.t {
                return Err(ProtocolError(format!(
                    "time goes backwards: t = {} is before the last measurement's t = {}",
                    z.t, last.t
                )));
            }
            if z.t == last.t {
                if z == last {
                    return Ok(Verdict::Repeat);
                }
                return Err(ProtocolError(format!(
                    "t = {} is the time of the last measurement, with different values \
                     (times must increase; an identical line is answered again)",
                    z.t
                )));
            }
        }
        if !region.is_free(z.position()) {
            let what = if region.in_boundary(z.position()) {
                "inside an obstacle"
            } else {
                "outside the region"
            };
            return Ok(Verdict::Outside(format!(
                "pose ({}, {}) is {what}: measurement not used; the command leads back inside",
                z.x, z.y
            )));
        }
        Ok(Verdict::Accept)
    }

    /// Records `z` as used.
    pub fn accept(&mut self, z: &Measurement) {
        self.last = Some(*z);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use radloc_core::math::Point;

    fn square() -> Region {
        let b = [
            Point::new(0.0, 0.0),
            Point::new(10.0, 0.0),
            Point::new(10.0, 10.0),
            Point::new(0.0, 10.0),
        ];
        let o = vec![vec![
            Point::new(4.0, 4.0),
            Point::new(6.0, 4.0),
            Point::new(6.0, 6.0),
            Point::new(4.0, 6.0),
        ]];
        Region::new(&b, &o).unwrap()
    }

    fn z(t: f64, x: f64, cps: f64) -> Measurement {
        Measurement {
            t,
            x,
            y: 1.0,
            heading: Some(0.0),
            cps,
        }
    }

    #[test]
    fn order_sign_and_region() {
        let r = square();
        let mut g = Gate::new();
        assert_eq!(g.check(&r, &z(0.0, 1.0, 0.0)), Ok(Verdict::Accept));
        g.accept(&z(0.0, 1.0, 0.0));
        assert!(
            g.check(&r, &z(1.0, 1.0, -1.0))
                .unwrap_err()
                .0
                .contains("negative")
        );
        assert!(
            g.check(&r, &z(-1.0, 1.0, 5.0))
                .unwrap_err()
                .0
                .contains("backwards")
        );
        assert_eq!(g.check(&r, &z(0.0, 1.0, 0.0)), Ok(Verdict::Repeat));
        assert!(
            g.check(&r, &z(0.0, 1.0, 3.0))
                .unwrap_err()
                .0
                .contains("times must increase")
        );
        assert!(
            matches!(g.check(&r, &z(1.0, 11.0, 3.0)), Ok(Verdict::Outside(w)) if w.contains("outside the region"))
        );
        let inside_obstacle = Measurement {
            y: 5.0,
            ..z(1.0, 5.0, 3.0)
        };
        assert!(
            matches!(g.check(&r, &inside_obstacle), Ok(Verdict::Outside(w)) if w.contains("inside an obstacle"))
        );
        assert_eq!(g.check(&r, &z(1.0, 2.0, 3.0)), Ok(Verdict::Accept));
    }
}
