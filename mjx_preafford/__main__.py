from mjx_preafford.data.collect import main

main()
