from mjx_preafford.learning.train import main

main()
