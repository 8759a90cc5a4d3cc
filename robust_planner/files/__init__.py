"""Files the package reads and writes for users: configs, joint-limit tables, plan files, the nodes' parameter
tables, and the shared resources of an installed copy."""
