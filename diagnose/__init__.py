"""flexarm.diagnose: recordings, the effect registry, the model, fits, selection, search, evidence, reports and the proof."""
