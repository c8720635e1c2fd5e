"""peekpass's built-in 2D hallway crowd simulator (a real backend, not a test double)."""
