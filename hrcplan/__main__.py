from hrcplan.cli import main

main()
