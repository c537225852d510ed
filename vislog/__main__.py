from vislog.cli.main import main

main()
