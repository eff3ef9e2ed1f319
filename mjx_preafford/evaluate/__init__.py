"""`python -m mjx_preafford.evaluate`: the command under its name; the tool is `mjx_preafford.evaluation.evaluate`."""
