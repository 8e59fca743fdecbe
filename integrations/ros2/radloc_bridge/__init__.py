"""ROS 2 bridge between a robot and `radloc online`.

`translate` and `client` are plain Python (no ROS needed, unit-tested);
`node` is the rclpy node that wires them to topics.
"""
