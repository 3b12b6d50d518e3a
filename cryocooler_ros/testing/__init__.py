"""Helpers for topic-level tests against the running graph (used by this project's tests and by users')."""
