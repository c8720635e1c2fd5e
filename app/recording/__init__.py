"""Recording runs to MCAP with the Foxglove SDK, reading them back, replay and re-planning.

Every tick of the peek-and-pass planner (Sharma & How, "Look Before You Leap")
can be recorded: the server records each mission (``app.recording.missions``),
``peekpass run --record FILE`` a headless episode (``app.recording.episode``).
``channels`` names the topics, ``convert`` turns a snapshot into messages,
``recorder`` is the queue and writer thread, ``process`` runs it in a child
process for the server (off the loop's GIL), ``reader`` reads a file back
(also a truncated one), ``replay`` serves it to the dashboard and ``replan``
re-runs a planner on its observations. docs/RECORDING.md describes the format.

It lives in ``app/`` because it records the app's own ``Snapshot`` (governor,
missions, the dashboard frame); nothing below ``app`` imports it.
"""
