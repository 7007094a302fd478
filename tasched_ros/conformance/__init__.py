"""The conformance kit: check a running driver node against docs/interfaces.md, rule by rule.

``tasched-conformance --site S --telescope T`` (or ``pytest --pyargs
tasched_ros.conformance.pytest_driver`` with ``TASCHED_CONFORMANCE_SITE`` / ``_TELESCOPE``
set) drives the driver through the contract and reports pass/fail per rule, as ASCOM's ConformU
does for an ASCOM driver.
"""
