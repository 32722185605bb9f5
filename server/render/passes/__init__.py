"""Render passes: one class per pass, its .glsl beside it; shared snippets are common_*.glsl."""
