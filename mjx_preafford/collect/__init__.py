"""`python -m mjx_preafford.collect`: the command under its name; the tool is `mjx_preafford.data.collect`."""
