"""The viser 3D view of the planner scene (``app.web.viz.scene.VizScene``)."""
