"""The ROS 2 link: a ``RobotBackend`` over rosbridge v2 (``roslibpy``), with no ROS installed here.

A ROS 2 robot runs ``rosbridge_server``; peekpass connects to it as a
websocket client, subscribes its laser scan, odometry and (optionally) person
tracks and map, and publishes the governed twist on ``/cmd_vel`` every tick.

- ``config``: topics, frames, distribution and timing (``RosConfig``);
- ``messages``: ROS messages (rosbridge JSON, or rosbags objects turned into
  the same dicts) parsed into plain, checked values, and the twist out;
- ``health``: stale data and clock jumps, the causes of a hold;
- ``observation``: the planner's ``Observation`` built causally from scans
  and odometry (shared with ``peekpass replan-rosbag``);
- ``people``: the seam for people from the scans (``PeopleSource``) and the
  lidar tracker of ``perception`` in it (``TrackerPeople``, the default
  without a tracks topic);
- ``backend``: ``RosBackend``, registered as ``ros`` in ``backend.BACKENDS``.
"""
