from cgaplan.cli.app import entry

entry()
