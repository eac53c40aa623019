"""Fracture patterns built from repeated cuts."""
