from roadreg.cli.main import main

main()
