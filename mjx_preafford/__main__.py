from mjx_preafford.collect import main

main()
