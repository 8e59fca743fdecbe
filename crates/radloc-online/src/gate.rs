//! Which measurements a session uses: the checks that depend on the
//! session or the scenario rather than on the line alone (the count rate's
//! sign and size, the time order and gaps, the region). The same gate
//! decides what a live session feeds to the engine and what
//! [`read_record_measurements`](crate::record::read_record_measurements)
//! hands to `radloc localize`, so both see the same measurements.
//!
//! A reading the detector cannot have produced, or a clock that jumps, is
//! refused before it reaches the filter: one such line must not poison a
//! session for good (a rate of 1e300 would leave every later estimate
//! undefined, a time of 1e308 would make every later measurement "go
//! backwards"). The [`Limits`]:
//!
//! * the rate is at most [`max_plausible_rate`] for the scenario's dead
//!   time and sample period (twice the counter's peak 1/(eτ) plus ten
//!   standard deviations of its noise; 38 706 cps for the reference
//!   detector);
//! * the time is within ±[`MAX_TIME`] s (10^10 s, three centuries: seconds
//!   since 1970 pass, milliseconds do not);
//! * the time is at most [`Limits::max_gap`] after the last measurement
//!   used: a day ([`MAX_GAP_S`]) or [`MAX_GAP_PERIODS`] sample periods,
//!   whichever is longer. A robot may pause (a battery swap, a break, an
//!   overnight stop) and go on; a jump of more than a day is a clock
//!   fault. After a longer pause, start a new session.

use crate::protocol::ProtocolError;
use radloc_core::geometry::Region;
use radloc_core::math::Real;
use radloc_core::measurement::Measurement;
use radloc_core::num::Compact;
use radloc_core::physics::max_plausible_rate;
use radloc_core::scenario::DetectorParams;

/// The largest |t| accepted (s).
pub const MAX_TIME: Real = 1e10;
/// The longest pause between two measurements used (s), at least.
pub const MAX_GAP_S: Real = 86_400.0;
/// The longest pause in sample periods, when that is longer than a day.
pub const MAX_GAP_PERIODS: Real = 1000.0;

/// What a well-formed measurement must keep to be used (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// The highest count rate (cps).
    pub max_rate: Real,
    /// The longest time after the last measurement used (s).
    pub max_gap: Real,
}

impl Limits {
    /// The limits for a detector.
    ///
    /// ```
    /// use radloc_core::Scenario;
    /// use radloc_online::gate::Limits;
    ///
    /// let s = Scenario::load(None, &[]).unwrap();
    /// let l = Limits::of(&s.detector);
    /// assert_eq!(l.max_rate.round(), 38_706.0);
    /// assert_eq!(l.max_gap, 86_400.0);
    /// ```
    pub fn of(detector: &DetectorParams) -> Self {
        Self {
            max_rate: max_plausible_rate(detector.dead_time, detector.sample_period),
            max_gap: MAX_GAP_S.max(MAX_GAP_PERIODS * detector.sample_period),
        }
    }
}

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

/// Why a measurement was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusal {
    /// A negative rate.
    NegativeRate,
    /// A rate above [`Limits::max_rate`].
    ImpossibleRate,
    /// |t| above [`MAX_TIME`].
    TimeOutOfRange,
    /// Before the last measurement used, or at its time with other values.
    TimeOrder,
    /// More than [`Limits::max_gap`] after the last measurement used.
    TimeGap,
}

/// A refused measurement: why, and the message of the error reply.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Refused {
    pub kind: Refusal,
    pub message: String,
}

impl From<Refused> for ProtocolError {
    fn from(r: Refused) -> Self {
        ProtocolError(r.message)
    }
}

/// The session's side of the checks: the limits and the last measurement
/// used.
#[derive(Debug, Clone)]
pub struct Gate {
    limits: Limits,
    last: Option<Measurement>,
}

impl Gate {
    pub fn new(limits: Limits) -> Self {
        Self { limits, last: None }
    }

    pub fn limits(&self) -> &Limits {
        &self.limits
    }

    /// The last measurement used.
    pub fn last(&self) -> Option<&Measurement> {
        self.last.as_ref()
    }

    /// Checks `z` against the session; an error means the line is refused
    /// and changes nothing. Checked in this order: the rate is not negative
    /// and not above the limit; |t| is in range; the time is after the
    /// last used measurement's (the same time with the same values is a
    /// [`Verdict::Repeat`]) and not more than the longest gap after it; the
    /// pose is free.
    pub fn check(&self, region: &Region, z: &Measurement) -> Result<Verdict, Refused> {
        let refuse = |kind, message| Err(Refused { kind, message });
        if z.cps < 0.0 {
            return refuse(
                Refusal::NegativeRate,
                format!(
                    "negative count rate: cps = {} (a rate is never below 0)",
                    Compact(z.cps)
                ),
            );
        }
        if z.cps > self.limits.max_rate {
            return refuse(
                Refusal::ImpossibleRate,
                format!(
                    "count rate cps = {} is above what the detector can report ({:.0} cps: twice \
                     its dead-time peak 1/(e·dead_time) plus noise): a faulty reading, not used",
                    Compact(z.cps),
                    self.limits.max_rate
                ),
            );
        }
        if z.t.abs() > MAX_TIME {
            return refuse(
                Refusal::TimeOutOfRange,
                format!(
                    "t = {} s is out of range (|t| at most {} s): send seconds",
                    Compact(z.t),
                    Compact(MAX_TIME)
                ),
            );
        }
        if let Some(last) = &self.last {
            if z.t < last.t {
                return refuse(
                    Refusal::TimeOrder,
                    format!(
                        "time goes backwards: t = {} is before the last measurement's t = {}",
                        Compact(z.t),
                        Compact(last.t)
                    ),
                );
            }
            if z.t == last.t {
                if z == last {
                    return Ok(Verdict::Repeat);
                }
                return refuse(
                    Refusal::TimeOrder,
                    format!(
                        "t = {} is the time of the last measurement, with different values \
                         (times must increase; an identical line is answered again)",
                        Compact(z.t)
                    ),
                );
            }
            if z.t - last.t > self.limits.max_gap {
                return refuse(
                    Refusal::TimeGap,
                    format!(
                        "time jumps ahead: t = {} is {} s after the last measurement's t = {} \
                         (at most {} s): a clock fault, not used; after a longer pause start a new session",
                        Compact(z.t),
                        Compact(z.t - last.t),
                        Compact(last.t),
                        Compact(self.limits.max_gap)
                    ),
                );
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
                Compact(z.x),
                Compact(z.y)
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

    /// The reference detector's limits: 38 706 cps, a day.
    fn gate() -> Gate {
        Gate::new(Limits {
            max_rate: max_plausible_rate(2e-5, 1.0),
            max_gap: MAX_GAP_S,
        })
    }

    fn refusal(g: &Gate, z: &Measurement) -> (Refusal, String) {
        let r = g.check(&square(), z).unwrap_err();
        (r.kind, r.message)
    }

    #[test]
    fn order_sign_and_region() {
        let r = square();
        let mut g = gate();
        assert_eq!(g.check(&r, &z(0.0, 1.0, 0.0)), Ok(Verdict::Accept));
        g.accept(&z(0.0, 1.0, 0.0));
        let (k, m) = refusal(&g, &z(1.0, 1.0, -1.0));
        assert_eq!(k, Refusal::NegativeRate);
        assert!(m.contains("negative"), "{m}");
        let (k, m) = refusal(&g, &z(-1.0, 1.0, 5.0));
        assert_eq!(k, Refusal::TimeOrder);
        assert!(m.contains("backwards"), "{m}");
        assert_eq!(g.check(&r, &z(0.0, 1.0, 0.0)), Ok(Verdict::Repeat));
        let (k, m) = refusal(&g, &z(0.0, 1.0, 3.0));
        assert_eq!(k, Refusal::TimeOrder);
        assert!(m.contains("times must increase"), "{m}");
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

    #[test]
    fn impossible_rates_are_refused_at_the_limit() {
        let r = square();
        let mut g = gate();
        let max = g.limits().max_rate;
        // At the limit: used; just above, or absurd: refused, before and
        // after the first measurement used.
        for last in [None, Some(z(0.0, 1.0, 500.0))] {
            if let Some(l) = &last {
                g.accept(l);
            }
            assert_eq!(g.check(&r, &z(1.0, 1.0, max)), Ok(Verdict::Accept));
            for cps in [max * (1.0 + 1e-12), 1e5, 1e300, Real::MAX] {
                let (k, m) = refusal(&g, &z(1.0, 1.0, cps));
                assert_eq!(k, Refusal::ImpossibleRate, "{cps}");
                assert!(
                    m.contains("above what the detector can report (38706 cps"),
                    "{m}"
                );
            }
        }
        // Huge numbers are written compactly.
        let (_, m) = refusal(&g, &z(1.0, 1.0, 1e300));
        assert!(m.contains("cps = 1e300 "), "{m}");
        // An impossible rate outside the region is an error, not a warning.
        assert_eq!(refusal(&g, &z(1.0, 50.0, 1e300)).0, Refusal::ImpossibleRate);
    }

    #[test]
    fn absurd_times_and_clock_jumps_are_refused() {
        let r = square();
        let mut g = gate();
        // Out of range, even as the first measurement.
        for t in [1e308, -1e308, 1.7e12, MAX_TIME * 1.000_001] {
            let (k, m) = refusal(&g, &z(t, 1.0, 500.0));
            assert_eq!(k, Refusal::TimeOutOfRange, "{t}");
            assert!(m.contains("out of range"), "{m}");
        }
        // Seconds since 1970 are fine.
        let t0 = 1.7e9;
        assert_eq!(g.check(&r, &z(t0, 1.0, 500.0)), Ok(Verdict::Accept));
        g.accept(&z(t0, 1.0, 500.0));
        // A pause of up to a day is fine; more is a clock fault.
        assert_eq!(
            g.check(&r, &z(t0 + MAX_GAP_S, 1.0, 500.0)),
            Ok(Verdict::Accept)
        );
        assert_eq!(
            g.check(&r, &z(t0 + 3600.0, 1.0, 500.0)),
            Ok(Verdict::Accept)
        );
        let (k, m) = refusal(&g, &z(t0 + MAX_GAP_S + 1.0, 1.0, 500.0));
        assert_eq!(k, Refusal::TimeGap);
        assert!(
            m.contains("time jumps ahead") && m.contains("at most 86400 s"),
            "{m}"
        );
        // The refused jump changed nothing: the next normal time is used.
        assert_eq!(g.check(&r, &z(t0 + 1.0, 1.0, 500.0)), Ok(Verdict::Accept));
    }

    #[test]
    fn limits_follow_the_detector() {
        let s = radloc_core::Scenario::load(None, &[]).unwrap();
        let l = Limits::of(&s.detector);
        assert_eq!(l.max_rate, max_plausible_rate(2e-5, 1.0));
        assert_eq!(l.max_gap, MAX_GAP_S);
        // A slow detector: 1000 sample periods, when longer than a day.
        let d = DetectorParams {
            sample_period: 600.0,
            ..s.detector
        };
        assert_eq!(Limits::of(&d).max_gap, 600_000.0);
        let d = DetectorParams {
            dead_time: 0.0,
            ..s.detector
        };
        assert_eq!(Limits::of(&d).max_rate, 1e9);
    }
}
