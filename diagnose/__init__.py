"""flexarm.diagnose: recordings, the effect registry, the model, fits, selection, search, evidence and reports; the proofs in flexarm.diagnose.proofs."""
