"""`python -m mjx_preafford.pipeline`: the command under its name; the tool is `mjx_preafford.experiment.pipeline`."""
