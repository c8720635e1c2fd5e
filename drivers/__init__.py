"""Robot backends: one interface (``RobotBackend``), chosen by name, imported on demand."""
