"""CI gates: suite files (``suite``), running their cases against thresholds with JUnit/JSON output
(``check``) and the pytest plugin that collects suite cases as test items (``pytest_plugin``)."""
