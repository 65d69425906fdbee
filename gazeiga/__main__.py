from gazeiga.cli import main

main()
