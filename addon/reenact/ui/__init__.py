"""Panels, properties, preferences and the viewport overlay."""
