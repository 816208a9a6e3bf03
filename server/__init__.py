"""Dualflow's server: the HTTP API around the language, runs as jobs, drawings, the 3D
view and the `dualflow` command.

Nothing outside `server` imports it but the tests; its public API is its modules without a
leading underscore: `app` (`create_app(settings, storage)`), `settings`, `storage`,
`serving`, `jobs`, `events`, `history`, `cli` and its commands, `drawing` (through its
`__init__`) and `view3d`. `drawing/_*.py` and `routers/_documents.py` are private to this
package (tests/test_architecture.py). docs/architecture.md and docs/api.md describe it.
"""
