"""Starts the radloc bridge with config/bridge.yaml."""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch_ros.actions import Node


def generate_launch_description():
    params = os.path.join(get_package_share_directory("radloc_bridge"), "config", "bridge.yaml")
    return LaunchDescription(
        [Node(package="radloc_bridge", executable="bridge", name="radloc_bridge", parameters=[params], output="screen")]
    )
