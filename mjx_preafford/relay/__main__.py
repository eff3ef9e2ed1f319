from mjx_preafford.policy.relay import main

main()
