"""The evaluation protocol: the sweep's cells, the episodes and the paper's tables."""
