"""Benchmarks of the web app itself (``stream``, ``load``) and of the CAN drive under its safety governor (``can``); ``dispatch`` routes every ``peekpass bench`` target."""
