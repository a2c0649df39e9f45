from hrc_cli.cli import main

main()
