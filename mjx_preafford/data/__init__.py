"""Data collection: its config, the worlds it collects in (scenes, objects, simulator, samplers,
camera), the record store and the collector."""
