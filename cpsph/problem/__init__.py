"""The problem: what is solved, independent of how.

The expression language (:mod:`.expr`), case files and their schema (:mod:`.case`, the built-in
``cases/*.toml``) and the exact and reference solutions (:mod:`.reference`). Imports nothing of the
layers above.
"""
