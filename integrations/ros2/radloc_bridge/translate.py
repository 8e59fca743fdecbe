"""Message translation between ROS 2 and the radloc online protocol.

Plain Python, no ROS import: messages are read by attribute (duck typing),
so the logic is tested without a ROS installation.

Conventions (docs/online.md):

* The protocol's frame is the scenario's local metric frame (x east,
  y north, metres; heading in radians counter-clockwise from +x). The
  robot's odometry frame is mapped into it by a fixed 2-D rigid transform
  (`Frame2D`): the pose of the odometry frame's origin in the scenario frame.
* One measurement per count-rate sample: the rate (cps, dead time included,
  integrated over one sample period) with the latest odometry pose.
* Commands: `geometry_msgs/Twist` with `linear.x = v` (m/s) and
  `angular.z = omega` (rad/s); zero when the survey is done, on an error,
  or when no reply came within the command timeout.
"""

import json
import math


def yaw_from_quaternion(x, y, z, w):
    """Rotation about +z (rad, in (-pi, pi]) of the unit quaternion (x, y, z, w)."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def stamp_seconds(stamp):
    """A builtin_interfaces/Time (sec, nanosec) in seconds."""
    return float(stamp.sec) + float(stamp.nanosec) * 1e-9


def wrap_angle(a):
    """Wraps an angle to (-pi, pi]."""
    r = math.fmod(a + math.pi, 2.0 * math.pi)
    if r <= 0.0:
        r += 2.0 * math.pi
    return r - math.pi


class Frame2D:
    """The odometry frame's origin (x, y, yaw) in the scenario frame."""

    def __init__(self, x=0.0, y=0.0, yaw=0.0):
        self.x = float(x)
        self.y = float(y)
        self.yaw = float(yaw)
        self._c = math.cos(self.yaw)
        self._s = math.sin(self.yaw)

    def is_identity(self):
        return self.x == 0.0 and self.y == 0.0 and self.yaw == 0.0

    def to_site(self, x, y, heading):
        """An odometry-frame pose in the scenario frame (identity: unchanged, bit for bit)."""
        if self.is_identity():
            return float(x), float(y), float(heading)
        return (
            self.x + self._c * x - self._s * y,
            self.y + self._s * x + self._c * y,
            wrap_angle(heading + self.yaw),
        )

    def to_odom(self, x, y):
        """A scenario-frame point in the odometry frame."""
        if self.is_identity():
            return float(x), float(y)
        dx, dy = x - self.x, y - self.y
        return self._c * dx + self._s * dy, -self._s * dx + self._c * dy


def pose_from_odometry(msg, frame):
    """(t, x, y, heading) of a nav_msgs/Odometry in the scenario frame."""
    p = msg.pose.pose.position
    q = msg.pose.pose.orientation
    heading = yaw_from_quaternion(q.x, q.y, q.z, q.w)
    x, y, h = frame.to_site(p.x, p.y, heading)
    return stamp_seconds(msg.header.stamp), x, y, h


def measurement_line(t, x, y, heading, cps):
    """The request line of one measurement, or None if a value is not a
    finite number (JSON has no NaN; the server refuses negative rates with
    an error reply, so those are sent as they are). Floats are written with
    repr, which round-trips exactly."""
    values = [float(v) for v in (t, x, y, heading, cps)]
    if not all(math.isfinite(v) for v in values):
        return None
    keys = ("t", "x", "y", "heading", "cps")
    return json.dumps(dict(zip(keys, values)), allow_nan=False, separators=(",", ":"))


ESTIMATE_LINE = '{"type":"estimate"}'
STOP_LINE = '{"type":"stop"}'


def parse_reply(line):
    """A reply line as a dict; an unreadable line as an error reply."""
    try:
        r = json.loads(line)
    except ValueError as e:
        return {"type": "error", "error": "unreadable reply: %s" % e}
    if not isinstance(r, dict) or "type" not in r:
        return {"type": "error", "error": "unexpected reply: %r" % (line,)}
    return r


def twist_from_reply(reply):
    """(linear.x, angular.z) to drive after `reply`: the command of a
    `command` reply (also with a warning: it leads back into the region),
    zero when done or for anything else."""
    if reply.get("type") != "command" or reply.get("done"):
        return 0.0, 0.0
    c = reply.get("command") or {}
    v, w = float(c.get("v", 0.0)), float(c.get("omega", 0.0))
    if not (math.isfinite(v) and math.isfinite(w)):
        return 0.0, 0.0
    return v, w


def sources_in_odom(reply, frame, valid_only=True):
    """[(x, y, intensity)] of the estimated sources, in the odometry frame."""
    out = []
    for s in reply.get("estimated_sources") or []:
        if valid_only and not s.get("valid"):
            continue
        x, y = frame.to_odom(s["x"], s["y"])
        out.append((x, y, s["intensity"]))
    return out


def estimate_json(reply):
    """The estimate part of a reply, as a compact JSON string (for a
    std_msgs/String topic)."""
    keys = (
        "t",
        "iteration",
        "planner",
        "done",
        "completed",
        "capped",
        "expected_source_count",
        "estimated_background",
        "estimated_sources",
        "visited_cells",
        "free_cells",
        "detection_limit",
        "warning",
    )
    return json.dumps({k: reply[k] for k in keys if k in reply}, separators=(",", ":"))


class Pairer:
    """Pairs each count-rate sample with the latest odometry pose.

    A sample is dropped (None, with the reason in `last_drop`) when no
    odometry has arrived, when the odometry is older than `max_age` seconds
    at the sample's time, or when the sample's time does not increase.
    """

    def __init__(self, max_age=0.5):
        self.max_age = float(max_age)
        self.pose = None  # (t, x, y, heading)
        self.last_t = None
        self.last_drop = None

    def on_odometry(self, t, x, y, heading):
        self.pose = (float(t), float(x), float(y), float(heading))

    def on_rate(self, t, cps):
        """The measurement line for a rate sample at time t, or None."""
        t = float(t)
        if self.pose is None:
            self.last_drop = "no odometry yet"
            return None
        pt, x, y, h = self.pose
        if t - pt > self.max_age:
            self.last_drop = "odometry %.3f s old" % (t - pt)
            return None
        if self.last_t is not None and t <= self.last_t:
            self.last_drop = "time does not increase"
            return None
        line = measurement_line(t, x, y, h, cps)
        if line is None:
            self.last_drop = "not a finite number"
            return None
        self.last_t = t
        self.last_drop = None
        return line


class CommandHold:
    """The command to publish now: the last reply's, until `timeout` seconds
    pass without a new one (then zero: the robot stops and waits)."""

    def __init__(self, timeout):
        self.timeout = float(timeout)
        self.twist = (0.0, 0.0)
        self.since = None
        self.done = False

    def update(self, reply, now):
        self.twist = twist_from_reply(reply)
        self.done = self.done or bool(reply.get("done"))
        self.since = float(now)

    def current(self, now):
        if self.done or self.since is None or float(now) - self.since > self.timeout:
            return 0.0, 0.0
        return self.twist
