"""Tests of the message translation (no ROS needed):
cd integrations/ros2 && python3 -m unittest discover -s test -v"""

import json
import math
import unittest
from types import SimpleNamespace as NS

from radloc_bridge.translate import (
    CommandHold,
    Frame2D,
    Pairer,
    estimate_json,
    measurement_line,
    parse_reply,
    pose_from_odometry,
    sources_in_odom,
    stamp_seconds,
    twist_from_reply,
    wrap_angle,
    yaw_from_quaternion,
)


def quaternion(yaw):
    return NS(x=0.0, y=0.0, z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0))


def odometry(sec, nanosec, x, y, yaw):
    return NS(
        header=NS(stamp=NS(sec=sec, nanosec=nanosec), frame_id="odom"),
        pose=NS(pose=NS(position=NS(x=x, y=y, z=0.0), orientation=quaternion(yaw))),
    )


def command(v, omega, done=False, **extra):
    r = {"type": "command", "t": 1.0, "command": {"v": v, "omega": omega}, "done": done}
    r.update(extra)
    return r


class Angles(unittest.TestCase):
    def test_yaw_of_quaternions(self):
        for yaw in (0.0, 0.3, -1.2, math.pi / 2, 3.0, -3.0):
            q = quaternion(yaw)
            self.assertAlmostEqual(yaw_from_quaternion(q.x, q.y, q.z, q.w), yaw, places=12)
        # A 180 degree turn about z.
        self.assertAlmostEqual(abs(yaw_from_quaternion(0.0, 0.0, 1.0, 0.0)), math.pi, places=12)
        # A pitched robot (slope) keeps its yaw: q = yaw(0.5) * pitch(0.2).
        cy, sy, cp, sp = math.cos(0.25), math.sin(0.25), math.cos(0.1), math.sin(0.1)
        q = (-sy * sp, cy * sp, sy * cp, cy * cp)
        self.assertAlmostEqual(yaw_from_quaternion(*q), 0.5, places=12)

    def test_wrap(self):
        self.assertAlmostEqual(wrap_angle(3 * math.pi), math.pi)
        self.assertAlmostEqual(wrap_angle(-math.pi), math.pi)
        self.assertAlmostEqual(wrap_angle(-0.5), -0.5)

    def test_stamp(self):
        self.assertEqual(stamp_seconds(NS(sec=12, nanosec=500000000)), 12.5)


class Frames(unittest.TestCase):
    def test_identity_is_exact(self):
        f = Frame2D()
        self.assertEqual(f.to_site(1.0 / 3.0, 2.7, 0.1), (1.0 / 3.0, 2.7, 0.1))
        self.assertEqual(f.to_odom(1.0 / 3.0, 2.7), (1.0 / 3.0, 2.7))

    def test_rigid_transform_and_back(self):
        # Odometry origin at (10, 5) in the site, rotated by 90 degrees.
        f = Frame2D(10.0, 5.0, math.pi / 2)
        x, y, h = f.to_site(1.0, 0.0, 0.0)
        self.assertAlmostEqual(x, 10.0)
        self.assertAlmostEqual(y, 6.0)
        self.assertAlmostEqual(h, math.pi / 2)
        ox, oy = f.to_odom(x, y)
        self.assertAlmostEqual(ox, 1.0)
        self.assertAlmostEqual(oy, 0.0)

    def test_odometry_pose(self):
        t, x, y, h = pose_from_odometry(odometry(3, 250000000, 1.5, -2.0, 0.7), Frame2D(1.0, 1.0, 0.0))
        self.assertEqual(t, 3.25)
        self.assertEqual((x, y), (2.5, -1.0))
        self.assertAlmostEqual(h, 0.7, places=12)


class Lines(unittest.TestCase):
    def test_measurement_line_round_trips(self):
        line = measurement_line(0.1 + 0.2, 1.0 / 3.0, -7.123456789012345e-05, -math.pi, 612.000000000001)
        d = json.loads(line)
        self.assertEqual(list(d), ["t", "x", "y", "heading", "cps"])
        self.assertEqual(d["t"], 0.1 + 0.2)
        self.assertEqual(d["x"], 1.0 / 3.0)
        self.assertEqual(d["cps"], 612.000000000001)
        self.assertNotIn(" ", line)

    def test_non_finite_values_are_not_sent(self):
        self.assertIsNone(measurement_line(1.0, 0.0, 0.0, 0.0, float("nan")))
        self.assertIsNone(measurement_line(1.0, float("inf"), 0.0, 0.0, 5.0))
        # A negative rate is the server's to refuse (with an error reply).
        self.assertIsNotNone(measurement_line(1.0, 0.0, 0.0, 0.0, -1.0))

    def test_replies(self):
        self.assertEqual(parse_reply("garbage")["type"], "error")
        self.assertEqual(parse_reply("[1]")["type"], "error")
        self.assertEqual(twist_from_reply(command(0.5, -0.39)), (0.5, -0.39))
        self.assertEqual(twist_from_reply(command(0.5, -0.39, done=True)), (0.0, 0.0))
        self.assertEqual(twist_from_reply({"type": "error", "error": "x"}), (0.0, 0.0))
        self.assertEqual(twist_from_reply({"type": "estimate"}), (0.0, 0.0))
        # Outside the region: the warning's command leads back; follow it.
        self.assertEqual(twist_from_reply(command(0.0, 0.785, warning="outside")), (0.0, 0.785))

    def test_sources_and_estimate(self):
        r = command(
            0.5,
            0.0,
            estimated_sources=[
                {"x": 12.0, "y": 6.0, "intensity": 18800.0, "var_x": 0.05, "var_y": 0.04, "valid": True},
                {"x": 3.0, "y": 3.0, "intensity": 900.0, "var_x": 9.0, "var_y": 9.0, "valid": False},
            ],
            expected_source_count=1.4,
        )
        self.assertEqual(sources_in_odom(r, Frame2D(2.0, 1.0, 0.0)), [(10.0, 5.0, 18800.0)])
        self.assertEqual(len(sources_in_odom(r, Frame2D(), valid_only=False)), 2)
        e = json.loads(estimate_json(r))
        self.assertEqual(e["expected_source_count"], 1.4)
        self.assertNotIn("command", e)
        self.assertNotIn("detection_limit", e)
        # With the detection stop, the server's replies carry the map's
        # summary: it reaches the estimate topic as it came.
        limit = {
            "confidence": 0.95,
            "target_cps_at_1m": 1000.0,
            "max_cps_at_1m": None,
            "p95_cps_at_1m": 2400.5,
            "area_fraction_below_target": 0.42,
        }
        e = json.loads(estimate_json(dict(r, detection_limit=limit)))
        self.assertEqual(e["detection_limit"], limit)


class Pairing(unittest.TestCase):
    def test_pairs_with_fresh_odometry_only(self):
        p = Pairer(max_age=0.5)
        self.assertIsNone(p.on_rate(1.0, 500.0))
        self.assertEqual(p.last_drop, "no odometry yet")
        p.on_odometry(1.0, 2.0, 3.0, 0.25)
        d = json.loads(p.on_rate(1.2, 512.5))
        self.assertEqual(d, {"t": 1.2, "x": 2.0, "y": 3.0, "heading": 0.25, "cps": 512.5})
        # Stale odometry.
        self.assertIsNone(p.on_rate(2.0, 500.0))
        self.assertIn("old", p.last_drop)
        # Time must increase.
        p.on_odometry(2.0, 2.1, 3.0, 0.25)
        self.assertIsNone(p.on_rate(1.2, 500.0))
        self.assertIsNotNone(p.on_rate(2.1, 500.0))
        self.assertIsNone(p.on_rate(2.2, float("nan")))


class Hold(unittest.TestCase):
    def test_watchdog_and_done(self):
        h = CommandHold(timeout=2.0)
        self.assertEqual(h.current(0.0), (0.0, 0.0))
        h.update(command(0.6, 0.0), now=10.0)
        self.assertEqual(h.current(11.9), (0.6, 0.0))
        self.assertEqual(h.current(12.1), (0.0, 0.0))
        h.update(command(0.4, 0.785, done=True), now=13.0)
        self.assertEqual(h.current(13.0), (0.0, 0.0))
        # Done stays done.
        h.update(command(0.4, 0.785), now=14.0)
        self.assertEqual(h.current(14.0), (0.0, 0.0))


if __name__ == "__main__":
    unittest.main()
