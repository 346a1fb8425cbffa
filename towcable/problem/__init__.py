"""The problem as data: the scenario, its terrain and capture models, the paper's case, and
the pickup OCP stated from a scenario."""
