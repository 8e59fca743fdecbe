"""rclpy node: a robot's odometry and count rate in, `radloc online`
commands and estimates out.

Subscribes:  odometry (nav_msgs/Odometry), count rate (std_msgs/Float64, cps,
             one message per sample period).
Publishes:   cmd_vel (geometry_msgs/Twist, at `publish_rate` Hz),
             radloc/estimate (std_msgs/String, JSON),
             radloc/sources (geometry_msgs/PoseArray, valid sources, odometry frame).

Run `radloc online --listen 7878 --record survey.jsonl` first, then
`ros2 run radloc_bridge bridge --ros-args -p server:=127.0.0.1:7878`.
See docs/online.md for the parameters.
"""

import rclpy
from geometry_msgs.msg import Pose, PoseArray, Twist
from nav_msgs.msg import Odometry
from rclpy.node import Node
from std_msgs.msg import Float64, String

from radloc_bridge.client import RadlocClient
from radloc_bridge.translate import (
    CommandHold,
    Frame2D,
    Pairer,
    estimate_json,
    parse_reply,
    pose_from_odometry,
    sources_in_odom,
)


class RadlocBridge(Node):
    def __init__(self):
        super().__init__("radloc_bridge")
        p = self.declare_parameter
        server = p("server", "127.0.0.1:7878").value
        self.frame = Frame2D(p("origin_x", 0.0).value, p("origin_y", 0.0).value, p("origin_yaw", 0.0).value)
        self.frame_id = p("frame_id", "odom").value
        self.pairer = Pairer(max_age=p("max_odom_age", 0.5).value)
        self.hold = CommandHold(timeout=p("command_timeout", 2.5).value)
        self.client = RadlocClient(server, timeout=p("reply_timeout", 2.0).value, retry=p("retry", 10.0).value)
        self.create_subscription(Odometry, p("odom_topic", "odom").value, self.on_odometry, 20)
        self.create_subscription(Float64, p("rate_topic", "radiation/cps").value, self.on_rate, 10)
        self.cmd = self.create_publisher(Twist, p("cmd_vel_topic", "cmd_vel").value, 10)
        self.estimate = self.create_publisher(String, p("estimate_topic", "radloc/estimate").value, 10)
        self.sources = self.create_publisher(PoseArray, p("sources_topic", "radloc/sources").value, 10)
        self.create_timer(1.0 / float(p("publish_rate", 10.0).value), self.publish_command)
        self.get_logger().info("radloc bridge: server %s" % server)

    def now(self):
        return self.get_clock().now().nanoseconds * 1e-9

    def on_odometry(self, msg):
        self.pairer.on_odometry(*pose_from_odometry(msg, self.frame))

    def on_rate(self, msg):
        line = self.pairer.on_rate(self.now(), msg.data)
        if line is None:
            self.get_logger().warn("count rate dropped: %s" % self.pairer.last_drop)
            return
        try:
            reply = parse_reply(self.client.exchange(line))
        except OSError as e:
            self.get_logger().error("radloc online unreachable: %s" % e)
            return
        if reply.get("type") == "error":
            self.get_logger().error("radloc online refused a measurement: %s" % reply.get("error"))
        if reply.get("warning"):
            self.get_logger().warn(reply["warning"])
        self.hold.update(reply, self.now())
        self.publish_command()
        if reply.get("type") == "command":
            self.publish_estimate(reply)
            if reply.get("done"):
                self.get_logger().info("survey done: %s" % estimate_json(reply))

    def publish_command(self):
        v, w = self.hold.current(self.now())
        t = Twist()
        t.linear.x = v
        t.angular.z = w
        self.cmd.publish(t)

    def publish_estimate(self, reply):
        self.estimate.publish(String(data=estimate_json(reply)))
        pa = PoseArray()
        pa.header.frame_id = self.frame_id
        pa.header.stamp = self.get_clock().now().to_msg()
        for x, y, _ in sources_in_odom(reply, self.frame):
            pose = Pose()
            pose.position.x = x
            pose.position.y = y
            pose.orientation.w = 1.0
            pa.poses.append(pose)
        self.sources.publish(pa)


def main(args=None):
    rclpy.init(args=args)
    node = RadlocBridge()
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        node.cmd.publish(Twist())  # stop the robot
        node.client.close()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
