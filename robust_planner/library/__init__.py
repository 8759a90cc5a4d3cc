"""Motion libraries: every move of a cell planned ahead, in parallel, resumable, served by the planner node.

:mod:`.spec` reads SPEC.yaml into entries, :mod:`.entry` turns an entry into a task and plans it (on any
worker), :mod:`.store` writes the library folder, :mod:`.run` plans the entries in a process pool or on a
Ray cluster, :mod:`.lookup` answers a request from a library. No rclpy here.
"""
