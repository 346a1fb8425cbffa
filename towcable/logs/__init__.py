"""Run logs: MCAP files with JSON-schema messages, written as a run goes and read back."""
