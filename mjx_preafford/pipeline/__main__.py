from mjx_preafford.experiment.pipeline import main

main()
