"""Real-time deployment: wall-clock plants over the wire (ROS 2 over Zenoh) and the
simulator served as a stand-in robot (docs/deploy.md). Needs the ``ros2`` extra."""
