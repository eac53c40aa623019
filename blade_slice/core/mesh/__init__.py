"""Mesh arrays and what is measured on them: layout, welding, parts, mass, hulls."""
