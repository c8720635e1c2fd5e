"""ROS 2 interchange without ROS: rosbag2 out and in, and the rosbridge link check.

- ``bag``: the ``rosbags`` typestore of a distribution (``people_msgs``
  registered), and messages built from rosbridge-style dicts;
- ``export``: ``peekpass export-rosbag RUN.mcap OUT_DIR`` (and ``run --rosbag``);
- ``replan``: ``peekpass replan-rosbag BAG_DIR --planner NAME``, the planner on a
  robot's recorded bag, observations built as the live ``ros`` backend builds them;
- ``check``: ``peekpass ros-check --rosbridge ws://HOST:9090``.
"""
