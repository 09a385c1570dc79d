from veloce_mj.launcher import entry

entry()
