"""Domains from meshes (placeholder until the mesh reader lands)."""
