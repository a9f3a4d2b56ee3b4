"""armdyn's tests: a package, so test files import their helpers by name.

``from tests.helpers import run_armdyn`` (pytest puts the repository's root on sys.path):
helpers.py runs the command line and holds the shared assertions, reference.py the
independent references of the dynamics, pages.py the pages in headless Chromium.
conftest.py has the fixtures and hooks only.
"""
