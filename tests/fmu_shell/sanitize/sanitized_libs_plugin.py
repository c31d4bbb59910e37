"""A pytest plugin (``-p sanitized_libs_plugin``) for a run on the sanitized C libraries of
``python_libs.py``: installs them before any test module imports the package, and prints at
the end which files of the three libraries the process had mapped (``loaded: {...}``), so the
parent test sees that the run used the sanitized copies and not the package's."""

from __future__ import annotations

import json

import python_libs

INSTALLED = python_libs.install()


def pytest_report_header(config) -> str:
    return f"sanitized libraries: {INSTALLED}"


def pytest_terminal_summary(terminalreporter) -> None:
    terminalreporter.write_line("loaded: " + json.dumps(python_libs.loaded()))
