"""Mesh making and loading behind ``server.render.mesh``: the car generator, file loading, repair."""
