"""`python -m mjx_preafford.relay`: the command under its name; the tool is `mjx_preafford.policy.relay`."""
