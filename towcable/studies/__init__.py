"""Parameter sweeps, their cases and the paper's reproduction verdicts."""
