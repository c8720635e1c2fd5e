"""The web face of the dashboard: the FastAPI app and everything it serves beside the loop.

Part of the dashboard app for the peek-and-pass planner of Sharma & How
("Look Before You Leap"). The rule of this package: a module belongs here
when it exists because the robot is served over a network (HTTP, WebSocket,
viser's 3D view, the e-stop port, Foxglove's live port) or for a page of the
dashboard; it calls ``app.runtime`` and never the other way round.

- ``main``: the app factory (``create_app``; ``app.main`` re-exports it), ``server``:
  ``peekpass serve``, ``ports``: its port checks, ``static``: where the page's files are;
- ``routes/``: one router per resource (state, control, params, missions, runs,
  tuning, stream, sim, health), ``replay``: recordings replayed on the page;
- ``viz/``: the viser 3D view and the access gate in front of it;
- ``security``, ``http_guard``, ``csp``, ``pacing``, ``ws_input``: access rules, request
  limits, the content security policy, request pacing and WebSocket input checks;
- ``schemas``, ``api_docs``, ``param_ranges``, ``ids``: the API's models, its offline
  docs, the sliders' ranges and the ids it takes in its paths;
- ``estop_listener`` and ``estop_door``: the reserved e-stop port (a network listener,
  its accept loop in a process of its own);
- ``recordings``, ``tuning``, ``tuning_recordings``: what the server hosts beside the
  loop: a recording per mission (and Foxglove's live port), the tuning jobs and
  their episodes recorded on demand.
"""
