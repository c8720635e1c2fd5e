"""Tests of the baseline planners."""
