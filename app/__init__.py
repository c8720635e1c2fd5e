"""peekpass application: settings, FastAPI app, control loop, viser view, CLI."""
