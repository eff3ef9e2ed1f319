"""`python -m mjx_preafford.train`: the command under its name; the tool is `mjx_preafford.learning.train`."""
