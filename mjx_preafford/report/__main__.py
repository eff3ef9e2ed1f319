from mjx_preafford.experiment.report import main

main()
