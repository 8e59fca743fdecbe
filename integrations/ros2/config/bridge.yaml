# Parameters of the radloc bridge (docs/online.md). Topic names are
# relative: remap or namespace them to your robot's.
radloc_bridge:
  ros__parameters:
    server: "127.0.0.1:7878"      # radloc online --listen 7878
    odom_topic: "odom"            # nav_msgs/Odometry
    rate_topic: "radiation/cps"   # std_msgs/Float64, one per sample period
    cmd_vel_topic: "cmd_vel"      # geometry_msgs/Twist
    estimate_topic: "radloc/estimate"
    sources_topic: "radloc/sources"
    frame_id: "odom"              # frame of the published sources
    # Pose of the odometry frame's origin in the scenario frame (m, m, rad).
    origin_x: 0.0
    origin_y: 0.0
    origin_yaw: 0.0
    max_odom_age: 0.5             # s; older odometry: the sample is dropped
    command_timeout: 2.5          # s without a reply: publish zero
    reply_timeout: 2.0            # s to wait for one reply
    retry: 10.0                   # s to keep reconnecting
    publish_rate: 10.0            # Hz of cmd_vel
