"""Helpers shared by the test folders (pytest puts this folder on sys.path for them)."""
