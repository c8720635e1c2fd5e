"""HTTP and WebSocket routes of the dashboard: one router per resource (see ``app.web.main``)."""
