"""The recording library: ticks to MCAP with the Foxglove SDK, read back, re-planned open loop.

Every tick of the peek-and-pass planner (Sharma & How, "Look Before You Leap")
can be recorded, by the server for each mission (``app.web.recordings``) and
by the headless runners (``peekpass run --record``, ``peekpass sweep --record``:
``recording.episode``, ``experiments.recorded``). ``snapshot`` is one tick as
the loop publishes it (with ``mission``'s types) and ``frames`` its dashboard
frame (``stream_schema`` the frame's wire types, ``stream_settings`` the
decimation counts they read); ``channels`` names the topics, ``convert`` turns
a snapshot into messages, ``recorder`` is the queue and writer thread,
``process`` runs it in a child process for the server (off the loop's GIL),
``reader`` and ``mcap_walk`` read a file back (also a truncated one) and
``replan`` re-runs a planner on its observations. docs/RECORDING.md describes
the format.

It sits below ``experiments`` and ``app`` (both import it) and above the
simulator, the governor and the planner, whose types a tick carries; it
imports neither ``app`` nor ``experiments``.
"""
