"""Helpers shared by test files (importable by name, unlike conftest modules)."""
