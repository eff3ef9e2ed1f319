"""Training one module: records into network batches, the losses, checkpoints and the trainer."""
