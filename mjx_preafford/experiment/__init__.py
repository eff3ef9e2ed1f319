"""One experiment end to end: the pipeline of every stage and the report of its results."""
