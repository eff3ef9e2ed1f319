"""The trained modules at work: inference on clouds, relay labels for the push module, and the notebook helpers."""
