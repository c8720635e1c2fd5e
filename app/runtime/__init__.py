"""The robot's runtime: the control loop and its wiring, with no web in it.

Part of the dashboard app for the peek-and-pass planner of Sharma & How
("Look Before You Leap"). The rule of this package: a module belongs here
when the loop needs it to drive the robot with no server running, i.e. it
runs on, or is called from, the loop thread, or hands the loop its parts.

- ``loop``: ``Runtime``, the fixed-rate tick (observe, plan, govern, send,
  publish a ``recording.snapshot.Snapshot``) and its commands;
- ``backends``: the backend the settings name, built for the loop;
- ``planner_process``: the planner in a child process, behind the planner protocols;
- ``tick_budget``: the tick's time budget and what a parameter change costs;
- ``missions`` and ``mission_controller``: the mission queue and the goal it drives;
- ``store``: the run history the loop writes (a bounded queue, one writer thread);
- ``errors``: the errors the loop's commands raise (the web translates them).

The governor and the fail-safe law live below, in ``safety`` and
``planner.failsafe``; the tick as data (snapshot, frame, mission types) in
``recording``. Nothing here imports ``app.web``: the web face (``app.web``)
translates HTTP, WebSocket and the e-stop port into calls of ``Runtime``.
"""
