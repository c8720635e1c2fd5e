"""The viser 3D view of the planner scene (``app.viz.scene.VizScene``)."""
