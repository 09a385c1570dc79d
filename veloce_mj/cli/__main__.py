from veloce_mj.cli import entry

entry()
