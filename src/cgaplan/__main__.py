from cgaplan.cli.entry import entry

entry()
