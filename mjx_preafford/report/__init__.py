"""`python -m mjx_preafford.report`: the command under its name; the tool is `mjx_preafford.experiment.report`."""
