from mjx_preafford.evaluation.evaluate import main

main()
