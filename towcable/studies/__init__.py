"""Parameter sweeps, their cases and the paper's reproduction verdicts."""

STUDIES = ("terrain", "gust", "wind", "snatch", "crosswind", "offset", "orbit")  # the named studies (light: the CLI's choices)
