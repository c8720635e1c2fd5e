"""Benchmarks behind ``peekpass bench NAME`` (one module each)."""
